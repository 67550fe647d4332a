"""Several processes writing one project at once, for the fault tests: each waits for a go file, then acts."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

# Waits for the go file, then does one store action and prints "ok" or the error line.
WRITER = """
import sys, time
from pathlib import Path
from labeling.errors import BarnlabError
from labeling.segmenting import label_frame
from labeling.project import Project
from labeling.run import FrameRef, Intrinsics, Run
from labeling.segmenters.base import Prompts
from labeling.splits import SplitPlan, plan_split, save_split
from tests.support.app_gui import isolated_settings  # noqa: F401 (autouse fixture: the app's settings stay in tmp_path)

folder, go, action, arg = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3], sys.argv[4]
with Project.open(folder) as project:
    work = {
        "split": lambda: save_split(project, "race", plan_split(project, SplitPlan(folds=3, seed=int(arg)))),
        "class": lambda: project.add_class("calf", "#ffe119", int(arg)),
        "run": lambda: project.add_run(Run("twin", Intrinsics(8, 8, 5, 5, 4, 4), 1000.0,
                                           [FrameRef(0, 0.0, folder / f"x{arg}.png")])),
        "label": lambda: [label_frame(project, "ab"[int(arg) % 2], int(arg) // 2 + 6 * i, "cow",
                                      Prompts(box=(10, 10, 110, 80))).id for i in range(2)],
    }[action]
    print("ready", flush=True)
    while not go.exists():
        time.sleep(0.002)
    try:
        print("ok", work(), flush=True)
    except BarnlabError as exc:
        print("error", exc, flush=True)
"""


def race(folder: Path, tmp_path: Path, action: str, count: int) -> list[str]:
    """``count`` processes doing ``action`` at the same moment; their output lines."""
    go = tmp_path / f"go-{action}-{len(list(tmp_path.glob('go-*')))}"
    procs = [subprocess.Popen([sys.executable, "-c", WRITER, str(folder), str(go), action, str(i)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
             for i in range(count)]
    for proc in procs:
        assert proc.stdout.readline().strip() == "ready", proc.stderr.read()
    go.touch()
    results = []
    for proc in procs:
        out, err = proc.stdout.read(), proc.stderr.read()  # not communicate(): it would skip what readline buffered
        assert proc.wait(timeout=120) == 0, err
        results.append(out.strip())
    return results
