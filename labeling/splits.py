"""Leak-free train/val/test splits of a project's annotated frames.

Frames of one run are strongly correlated in time, so frames are never split at
random. Only *annotated* frames (at least one annotation, whatever their
labeling flag or status) take part: they are what an export writes.

- ``blocks``: each run's annotated frames, in frame order, are cut into K
  contiguous blocks of near-equal count. A seeded permutation per run picks
  which block is validation in fold i, so every block is validation in exactly
  one fold. Annotated frames within ``buffer_frames`` frames (distance in the
  run's frame indices, which count every recorded frame, not only annotated
  ones) or ``buffer_seconds`` (distance in timestamps) of a validation frame
  get role ``buffer`` in that fold: neither train nor val.
- ``leave-one-run-out``: fold i validates on the i-th run (project order) and
  trains on the others; buffers do not apply, runs share no frames.

Test runs get role ``test`` in every fold and are never train or val.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field, replace

import numpy as np

from labeling.choices import SPLIT_MODES
from labeling.errors import BarnlabError

MODES = SPLIT_MODES
ROLES = ("train", "val", "buffer", "test")


@dataclass(frozen=True)
class SplitPlan:
    """What to split and how; ``folds`` is ignored in leave-one-run-out (one fold per run)."""

    mode: str = "blocks"
    folds: int = 5
    buffer_frames: int = 0
    buffer_seconds: float | None = None
    test_runs: tuple[str, ...] = ()
    seed: int = 0

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise BarnlabError(f"unknown split mode {self.mode!r}; use one of {', '.join(MODES)}")
        if self.mode == "blocks" and self.folds < 2:
            raise BarnlabError(f"a split needs at least 2 folds, got {self.folds}")
        if self.buffer_frames < 0 or (self.buffer_seconds is not None and self.buffer_seconds < 0):
            raise BarnlabError("the buffer must not be negative")
        if self.buffer_frames and self.buffer_seconds is not None:
            raise BarnlabError("give the buffer in frames or in seconds, not both")
        if self.seed < 0:
            raise BarnlabError(f"the seed must be a non-negative integer, got {self.seed}")
        object.__setattr__(self, "test_runs", tuple(self.test_runs))

    def params(self, folds: int) -> dict:
        """The plan as stored with the split; ``folds`` is the number actually made."""
        return {"mode": self.mode, "folds": folds, "buffer_frames": self.buffer_frames,
                "buffer_seconds": self.buffer_seconds, "test_runs": list(self.test_runs), "seed": self.seed}

    @classmethod
    def from_params(cls, params: dict) -> "SplitPlan":
        return cls(params["mode"], params["folds"], params["buffer_frames"], params["buffer_seconds"],
                   tuple(params["test_runs"]), params["seed"])


def describe_split(params: dict) -> str:
    """A stored split's parameters (:meth:`SplitPlan.params`) in one line, as the GUI and the CLI show them."""
    if params["mode"] == "blocks":
        if params["buffer_seconds"] is not None:
            buffer = f"buffer {params['buffer_seconds']:g} s"
        else:
            buffer = f"buffer {params['buffer_frames']} frames"
        parts = [f"blocks, {params['folds']} folds", buffer]
    else:
        parts = [f"leave-one-run-out, {params['folds']} folds"]
    parts.append("test runs: " + (", ".join(params["test_runs"]) or "none"))
    parts.append(f"seed {params['seed']}")
    return ", ".join(parts)


@dataclass(frozen=True)
class SplitResult:
    """Role of every annotated frame in every fold: ``roles[(run, frame_index)][fold]``."""

    plan: SplitPlan
    folds: int
    roles: dict[tuple[str, int], tuple[str, ...]] = field(repr=False)

    @property
    def params(self) -> dict:
        return self.plan.params(self.folds)

    def rows(self) -> list[tuple[int, str, int, str]]:
        """``(fold, run, frame_index, role)`` rows, as :meth:`Project.save_split` takes them."""
        return [(fold, run, index, roles[fold])
                for fold in range(self.folds) for (run, index), roles in self.roles.items()]

    def frames(self, fold: int, role: str) -> list[tuple[str, int]]:
        """``(run, frame_index)`` of the frames with ``role`` in ``fold``, in run and frame order."""
        return [key for key, roles in self.roles.items() if roles[fold] == role]

    def runs(self) -> list[str]:
        return list(dict.fromkeys(run for run, _ in self.roles))

    def timeline(self, fold: int) -> dict[str, list[tuple[int, int, str]]]:
        """Per run, ``(first_frame, last_frame, role)`` spans of consecutive annotated frames sharing a role.

        For drawing a run as a coloured bar; frames between two annotated
        frames of one span belong to it.
        """
        spans: dict[str, list[tuple[int, int, str]]] = {}
        for (run, index), roles in self.roles.items():
            run_spans = spans.setdefault(run, [])
            if run_spans and run_spans[-1][2] == roles[fold]:
                run_spans[-1] = (run_spans[-1][0], index, roles[fold])
            else:
                run_spans.append((index, index, roles[fold]))
        return spans


def plan_split(project, plan: SplitPlan) -> SplitResult:
    """Assign train/val/buffer/test roles to every annotated frame of ``project`` for each fold."""
    run_names = [r.name for r in project.runs()]
    unknown = [r for r in plan.test_runs if r not in run_names]
    if unknown:
        raise BarnlabError(f"{project.label}: no run named {', '.join(map(repr, unknown))} for the test runs "
                           f"(runs: {', '.join(run_names) or 'none'})", setting="test runs")
    labeled = {name: project.labeled_frames(name) for name in run_names}
    labeled = {name: frames for name, frames in labeled.items() if frames}
    if not labeled:
        raise BarnlabError(f"{project.label}: no annotated frames to split; label some frames first")
    fold_runs = [name for name in labeled if name not in plan.test_runs]
    if not fold_runs:
        raise BarnlabError("every run with annotations is a test run; nothing is left for train and val")
    if plan.mode == "blocks":
        folds = plan.folds
        per_run = {name: _block_roles(project, name, labeled[name], plan) for name in fold_runs}
    else:
        folds = len(fold_runs)
        if folds < 2:
            raise BarnlabError(f"leave-one-run-out needs at least 2 annotated non-test runs, found {folds}")
        per_run = {name: [("val" if k == i else "train",) * len(labeled[name]) for k in range(folds)]
                   for i, name in enumerate(fold_runs)}
    roles: dict[tuple[str, int], tuple[str, ...]] = {}
    for name, frames in labeled.items():
        if name in plan.test_runs:
            roles.update({(name, index): ("test",) * folds for index in frames})
        else:
            by_fold = per_run[name]
            roles.update({(name, index): tuple(by_fold[k][j] for k in range(folds))
                          for j, index in enumerate(frames)})
    return SplitResult(replace(plan, folds=folds), folds, roles)


def _block_roles(project, run: str, frames: list[int], plan: SplitPlan) -> list[list[str]]:
    """``roles[fold][j]`` for the j-th annotated frame of ``run`` in blocks mode."""
    k = plan.folds
    if len(frames) < k:
        raise BarnlabError(f"run {run!r} has {len(frames)} annotated frames, fewer than the {k} folds; "
                           f"use {max(2, len(frames))} folds or fewer, or make {run!r} a test run", setting="folds")
    if plan.buffer_seconds is not None:
        stamps = {f.index: f.timestamp for f in project.run(run).frames}
        positions, reach = np.array([stamps[i] for i in frames], dtype=float), plan.buffer_seconds
    else:
        positions, reach = np.asarray(frames, dtype=float), plan.buffer_frames
    blocks = np.array_split(np.arange(len(frames)), k)
    order = np.random.default_rng([plan.seed, zlib.crc32(run.encode())]).permutation(k)
    result = []
    for fold in range(k):
        val = blocks[order[fold]]
        roles = np.where(_distance_to(positions, np.sort(positions[val])) <= reach, "buffer", "train").astype(object)
        roles[val] = "val"
        result.append(list(roles))
    return result


def _distance_to(positions: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Distance from each position to the nearest of the sorted ``targets``."""
    right = np.clip(np.searchsorted(targets, positions), 0, len(targets) - 1)
    left = np.clip(right - 1, 0, len(targets) - 1)
    return np.minimum(np.abs(positions - targets[left]), np.abs(positions - targets[right]))


def save_split(project, name: str, result: SplitResult, replace: bool = False) -> None:
    """Store ``result`` in the project under ``name``; refuse to replace an existing plan unless asked."""
    if not name.strip():
        raise BarnlabError("a split needs a name")
    project.save_split(name, result.params, result.rows(), replace)


def load_split(project, name: str) -> SplitResult:
    """A stored split plan, as :func:`plan_split` returned it."""
    rows = project.split_roles(name)
    params = next(s.params for s in project.splits() if s.name == name)
    folds = params["folds"]
    roles: dict[tuple[str, int], list[str]] = {}
    for fold, run, index, role in rows:
        roles.setdefault((run, index), [""] * folds)[fold] = role
    return SplitResult(SplitPlan.from_params(params), folds, {key: tuple(r) for key, r in roles.items()})
