"""Several annotator processes labeling one project at once, for the team load test and benchmark.

Each annotator walks its list of frames as the app does: it claims the frame (releasing the one it leaves),
looks at it (:meth:`Project.see_frame`), thinks a moment, then saves one mask. Some frames are on two lists
on purpose; an annotator who finds such a frame claimed by the other labels it anyway (as a user who clicks
it in the strip), so their saves meet: a refused save (:class:`EditConflict`) is reported, the frame
reloaded and the save made again. Each saved annotation carries, in its prompts, the frame version it was
made on: :func:`check` proves from the database alone that no two saves on a frame started from the same
version (no lost update went unnoticed) and that everything reported as saved is there.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from labeling.project import Project
from labeling.run import FrameRef, Intrinsics, Run

REPO = Path(__file__).resolve().parents[2]
RUN = "alley"
SIZE = (480, 640)

# argv: folder, user, frames (JSON list), go file, think seconds. Prints one JSON line per event.
ANNOTATOR = """
import json, random, sys, time
from pathlib import Path
import numpy as np
from labeling.project import Project
from labeling.project_server_errors import ServerUnreachable
from labeling.project_team import EditConflict

folder, user, go, think = sys.argv[1], sys.argv[2], Path(sys.argv[4]), float(sys.argv[5])
frames = json.loads(sys.argv[3])
project = Project.open(folder)
project.user = user
rng = random.Random(user)


def retry(step):  # the server is gone: say so, keep what is not saved, try again until it is back
    while True:
        try:
            return step()
        except ServerUnreachable:
            print(json.dumps({"event": "lost"}), flush=True)
            time.sleep(0.2)


print(json.dumps({"event": "ready"}), flush=True)
while not go.exists():
    time.sleep(0.002)
leaving = None
for index in frames:
    claim = retry(lambda: project.claim_frame("alley", index, leaving=leaving))
    leaving = ("alley", index)
    if claim.user != user:
        print(json.dumps({"event": "claimed", "frame": index, "by": claim.user}), flush=True)
    mask = np.zeros((480, 640), bool)
    top, left = rng.randrange(0, 400), rng.randrange(0, 560)
    mask[top:top + 80, left:left + 80] = True
    while True:
        seen = retry(lambda: project.see_frame("alley", index))
        time.sleep(rng.uniform(0, think))
        start = time.perf_counter()
        try:
            a = project.add_annotation("alley", index, "cow", mask, "manual", {"seen": seen})
        except EditConflict as exc:
            print(json.dumps({"event": "conflict", "frame": index, "by": exc.by}), flush=True)
            continue  # reload (look again) and save again
        except ServerUnreachable:  # the mask stays in memory; saved again once the server is back
            print(json.dumps({"event": "lost", "frame": index}), flush=True)
            time.sleep(0.2)
            continue
        ms = (time.perf_counter() - start) * 1000
        print(json.dumps({"event": "saved", "frame": index, "id": a.id, "seen": seen, "area": a.area, "ms": ms}),
              flush=True)
        break
retry(lambda: project.release_frame("alley", frames[-1]))
print(json.dumps({"event": "done"}), flush=True)
"""


def make_load_project(location: Path | str, frames: int, frames_dir: Path) -> Path | str:
    """A project (a folder, or a PostgreSQL URL) with one run of ``frames`` 640x480 frames (never read)."""
    with Project.create(location) as project:
        project.add_run(Run(RUN, Intrinsics(SIZE[1], SIZE[0], 525.0, 525.0, 319.5, 239.5), 1000.0,
                            [FrameRef(i, i / 30, frames_dir / f"{i}.png") for i in range(frames)]))
    return location


def plan(annotators: int, per_annotator: int, shared: int, seed: int = 0) -> tuple[list[list[int]], int]:
    """Each annotator's frames and the number of frames of the run. Of each annotator's ``per_annotator``
    frames, ``shared`` are also on the next annotator's list and ``shared`` on the previous one's, at the same
    places of both lists, so both come to them at about the same time (``annotators`` must be even)."""
    own = per_annotator - 2 * shared
    if own < 0 or annotators % 2 or (shared and per_annotator // (2 * shared) < 1):
        raise ValueError("needs an even number of annotators and at most half of each list shared")
    total = annotators * (own + shared)
    frames = np.random.default_rng(seed).permutation(total).tolist()
    owns = [frames[k * own:(k + 1) * own] for k in range(annotators)]
    pairs = [frames[annotators * own + k * shared:annotators * own + (k + 1) * shared] for k in range(annotators)]
    step = per_annotator // (2 * shared) if shared else 0
    places = ([2 * j * step for j in range(shared)], [2 * j * step + step for j in range(shared)])
    lists = []
    for k in range(annotators):
        first, second = (pairs[k], pairs[k - 1]) if k % 2 == 0 else (pairs[k - 1], pairs[k])
        order: list[int | None] = [None] * per_annotator
        for slots, chosen in zip(places, (first, second)):
            for slot, index in zip(slots, chosen):
                order[slot] = index
        rest = iter(owns[k])
        lists.append([next(rest) if index is None else index for index in order])
    return lists, total


@dataclass
class LoadResult:
    events: list[dict] = field(default_factory=list)
    killed: list[str] = field(default_factory=list)
    seconds: float = 0.0


def start_annotator(folder: Path, user: str, frames: list[int], go: Path, think: float) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", ANNOTATOR, str(folder), user, json.dumps(frames), str(go),
                             str(think)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    line = proc.stdout.readline()
    assert json.loads(line or "{}").get("event") == "ready", proc.stderr.read()
    return proc


def run_load(folder: Path | str, lists: list[list[int]], go: Path, think: float = 0.004,
             kill_after: int | None = None, server=None) -> LoadResult:
    """Run one annotator process per list at once; with ``kill_after`` the first is SIGKILLed after that many
    saves and started again on the frames it had not saved (its reported saves must all be kept). With a
    PostgreSQL ``server`` (:class:`tests.support.postgres_server.PostgresServer`) the server is killed instead
    (``pg_ctl stop -m immediate``) and started again a second later; the annotators retry meanwhile."""
    users = [f"annotator{k}" for k in range(len(lists))]
    procs = {user: start_annotator(folder, user, frames, go, think) for user, frames in zip(users, lists)}
    result = LoadResult()
    start = time.perf_counter()
    go.touch()
    if kill_after is not None and server is not None:
        saved = 0
        for line in procs[users[0]].stdout:
            result.events.append({**json.loads(line), "user": users[0]})
            saved += result.events[-1]["event"] == "saved"
            if saved == kill_after:
                break
        server.stop("immediate")
        time.sleep(1.0)
        server.start()
        result.killed.append("server")
    elif kill_after is not None:
        victim = procs[users[0]]
        saved = []
        for line in victim.stdout:
            event = {**json.loads(line), "user": users[0]}
            result.events.append(event)
            if event["event"] == "saved":
                saved.append(event["frame"])
                if len(saved) == kill_after:
                    victim.send_signal(signal.SIGKILL)
                    break
        victim.wait()
        result.events += [{**json.loads(line), "user": users[0]} for line in victim.stdout.read().splitlines()]
        result.killed.append(users[0])
        done = {e["frame"] for e in result.events if e["event"] == "saved"}
        remaining = [i for i in lists[0] if i not in done]
        procs[users[0]] = start_annotator(folder, users[0], remaining, go, think)  # restarted: carries on
    for user, proc in procs.items():
        out, err = proc.communicate(timeout=600)
        assert proc.returncode == 0, err[-2000:]
        result.events += [{**json.loads(line), "user": user} for line in out.splitlines()]
    result.seconds = time.perf_counter() - start
    return result


@dataclass(frozen=True)
class LoadReport:
    saves: int
    conflicts: int
    claims_refused: int
    p50_ms: float
    p95_ms: float
    saves_per_second: float
    lost: int  # times an annotator was told the connection was lost (and retried)


def check(folder: Path, result: LoadResult, lists: list[list[int]]) -> LoadReport:
    """Assert that nothing reported as saved is missing, that each frame's saves form one chain of versions
    (every concurrent save was refused and made again), and that every frame of every list was labeled."""
    saved = [e for e in result.events if e["event"] == "saved"]
    with Project.open(folder, write=False) as project:
        stored = {a.id: a for a in project.annotations(RUN)}
        for event in saved:
            a = stored.get(event["id"])
            assert a is not None, f"annotation {event['id']} reported saved by {event['user']} is missing"
            assert (a.frame_index, a.author, a.area, a.prompts["seen"]) == (
                event["frame"], event["user"], event["area"], event["seen"])
        by_frame: dict[int, list[int]] = {}
        for a in stored.values():
            by_frame.setdefault(a.frame_index, []).append(a.prompts["seen"])
        for index, seen in by_frame.items():
            assert sorted(seen) == list(range(len(seen))), f"frame {index}: saves from versions {sorted(seen)}"
            assert project.frame_version(RUN, index)[0] == len(seen)
        labeled = {i for frames in lists for i in frames}
        assert set(by_frame) == labeled
        left = {claim.user for claim in project.claims(RUN).values()}
        assert left <= set(result.killed), f"claims left behind by {left}"  # a killed one's expire
    expected = sum(Counter(i for frames in lists for i in frames).values())
    assert len(saved) >= expected  # every frame of every list saved, once per list it is on
    lost_saves = sum(e["event"] == "lost" and "frame" in e for e in result.events)  # committed, maybe
    assert 0 <= len(stored) - len(saved) <= len(result.killed) + lost_saves  # a killed one may die after commit
    latencies = np.array([e["ms"] for e in saved])
    return LoadReport(len(saved), sum(e["event"] == "conflict" for e in result.events),
                      sum(e["event"] == "claimed" for e in result.events), float(np.percentile(latencies, 50)),
                      float(np.percentile(latencies, 95)), len(saved) / result.seconds,
                      sum(e["event"] == "lost" for e in result.events))
