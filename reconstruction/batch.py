"""``barnlab batch``: one task per run of a project, on a process pool or a Ray cluster.

:func:`batch_tasks` builds the task list, :func:`run_batch` skips the runs whose
result in the project cache is current, runs the rest on an engine
(:mod:`reconstruction.batch_engines`), reports progress per run and overall,
and collects each run's outcome: a failing run is reported with its error
while the others go on. Cancelling (the ``progress`` callback raising
:class:`labeling.errors.Cancelled`, or Ctrl+C) stops every worker at its next
progress report and waits for it, so nothing is half-written.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

from labeling.errors import BarnlabError, Cancelled
from labeling.progress import Progress, silent
from labeling.project import Project
from reconstruction.batch_engines import Outcome, ProcessPoolEngine, RayEngine
from reconstruction.batch_tasks import KINDS, BatchTask, is_current

ENGINES = ("local", "ray")
RunProgress = Callable[[str, int, int, str], None]  # (run, done, total, text)


@dataclass
class BatchReport:
    """The runs skipped as current, and the outcome of every run that was executed."""

    skipped: list[str] = field(default_factory=list)
    outcomes: list[Outcome] = field(default_factory=list)

    @property
    def failed(self) -> list[Outcome]:
        return [o for o in self.outcomes if not o.ok]

    def summary(self) -> str:
        done = len(self.outcomes) - len(self.failed)
        return f"{done} done, {len(self.failed)} failed, {len(self.skipped)} already current"


def batch_tasks(project_folder: str | Path, kind: str, runs: Sequence[str] | None, options: dict) -> list[BatchTask]:
    """One task per run (``runs`` None: every run of the project), checked against the project."""
    if kind not in KINDS:
        raise BarnlabError(f"unknown batch task {kind!r}; use one of {', '.join(KINDS)}")
    with Project.open(project_folder) as project:
        location, label = str(project.location), project.label  # a folder, resolved, or a shared project's URL
        names = [r.name for r in project.runs()]
        chosen = list(runs) if runs is not None else names
        unknown = [r for r in chosen if r not in names]
        if unknown:
            raise BarnlabError(f"{label}: no run named {', '.join(unknown)} (runs: {', '.join(names) or 'none'})")
    if not chosen:
        raise BarnlabError(f"{label}: the project has no runs")
    return [BatchTask(kind, location, run, dict(options)) for run in chosen]


def make_engine(name: str = "local", address: str | None = None, workers: int | None = None):
    """The process pool (``local``) or a Ray engine (``address`` None: a local Ray)."""
    if name == "local":
        return ProcessPoolEngine(workers)
    if name == "ray":
        return RayEngine(address)
    raise BarnlabError(f"unknown engine {name!r}; use one of {', '.join(ENGINES)}")


def run_batch(tasks: Sequence[BatchTask], engine, progress: Progress = silent,
              run_progress: RunProgress | None = None, force: bool = False) -> BatchReport:
    """Run the tasks whose result is not current (all with ``force``) on ``engine`` and collect the outcomes.

    ``progress(done, total, text)`` reports finished runs, ``run_progress(run, done,
    total, text)`` each run's own progress; either may raise Cancelled. The engine
    is not closed here.
    """
    report = BatchReport()
    todo = []
    for task in tasks:
        if not force and is_current(task):
            report.skipped.append(task.run)
        else:
            todo.append(task)
    pending = {engine.submit(task): task for task in todo}
    progress(0, len(todo), f"{len(todo)} runs to do, {len(report.skipped)} current")
    try:
        while pending:
            finished, events = engine.wait(list(pending), 0.2)
            for event in events:
                if run_progress:
                    run_progress(*event)
            for handle in finished:
                del pending[handle]
                outcome = engine.outcome(handle)
                report.outcomes.append(outcome)
                progress(len(report.outcomes), len(todo), f"{outcome.task.run} {'done' if outcome.ok else 'failed'}")
    except (Cancelled, KeyboardInterrupt):
        _stop(engine, pending)
        raise Cancelled(f"batch {tasks[0].kind}") from None
    return report


def _stop(engine, pending: dict) -> None:
    """Tell every worker to stop and wait until each has cleaned up (Ctrl+C again does not skip this)."""
    engine.cancel()
    while pending:
        try:
            finished, _ = engine.wait(list(pending), 0.5)
        except KeyboardInterrupt:
            continue
        for handle in finished:
            del pending[handle]
