"""Per-frame labeling state of a run (for the frame strip) and "next unlabeled" navigation."""

from __future__ import annotations

from typing import Collection

from labeling.project import Project

STATES = ("todo", "labeled", "in_progress", "done", "skipped")


def frame_states(project: Project, run: str) -> dict[int, str]:
    """State of every labeling frame: an explicit done/skipped/in_progress status wins, else labeled or todo."""
    labeled = set(project.labeled_frames(run))
    states = {}
    for index, status in project.frame_statuses(run).items():
        if status == "todo":
            states[index] = "labeled" if index in labeled else "todo"
        else:
            states[index] = status
    return dict(sorted(states.items()))


def next_unlabeled(states: dict[int, str], current: int | None, taken: Collection[int] = ()) -> int | None:
    """The first ``todo`` frame after ``current`` (wrapping around) that is not ``taken`` (open in someone
    else's window), or None when none is left."""
    order = list(states)
    start = order.index(current) + 1 if current in states else 0
    for index in order[start:] + order[:start]:
        if states[index] == "todo" and index != current and index not in taken:
            return index
    return None


def stepped(order: list[int], current: int | None, delta: int) -> int:
    """The frame ``delta`` places from ``current`` in ``order`` (from the first when ``current`` is not in it),
    held at either end."""
    position = order.index(current) if current in order else 0
    return order[max(0, min(len(order) - 1, position + delta))]
