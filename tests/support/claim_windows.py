"""A window's claim in another process, for the tests of releasing what a crashed window held: the process
claims one frame with a claim ledger, then exits without releasing it (a crash) or waits until its input closes
(a window still open)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

WINDOW = """
import os, sys
from pathlib import Path
from labeling.claims import ClaimLedger, open_frame
from labeling.project import Project

location, user, run, frame, ledger, ending = sys.argv[1:]
project = Project.open(location)
project.user = user
open_frame(project, run, int(frame), ledger=ClaimLedger(Path(ledger)))
print("holding", flush=True)
if ending == "crash":
    os._exit(0)  # no release, no close: as a window that crashed
sys.stdin.read()  # a window still open, until the test closes its input
"""


def window_process(location, user: str, run: str, frame: int, ledger: Path, crash: bool) -> subprocess.Popen:
    """The process, once it holds the frame (with ``crash``: already gone)."""
    proc = subprocess.Popen([sys.executable, "-c", WINDOW, str(location), user, run, str(frame), str(ledger),
                             "crash" if crash else "open"], cwd=REPO, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "holding", proc.stderr.read()
    if crash:
        assert proc.wait(timeout=60) == 0
    return proc
