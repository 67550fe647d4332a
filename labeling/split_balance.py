"""Class balance of a split: frames, annotated pixels and class frequency per fold and role."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from labeling.splits import SplitResult


@dataclass(frozen=True)
class BalanceRow:
    """One fold and role; ``fold`` is None for the test role, which is the same in every fold.

    ``pixels`` sums annotation areas per class (overlapping annotations count
    for each of their classes); ``fraction`` is the share of the row's frames
    with at least one annotation of the class.
    """

    fold: int | None
    role: str
    frames: int
    pixels: dict[str, int]
    fraction: dict[str, float]


@dataclass(frozen=True)
class BalanceReport:
    classes: list[str]
    rows: list[BalanceRow]
    warnings: list[str]

    def to_dict(self) -> dict:
        return {"classes": self.classes, "rows": [asdict(r) for r in self.rows], "warnings": self.warnings}


def balance_report(project, result: SplitResult) -> BalanceReport:
    """Balance of ``result`` over the project's current annotations, with warnings for missing classes."""
    classes = [c.name for c in project.classes()]
    areas = project.class_areas()
    groups: list[tuple[int | None, str, list[tuple[str, int]]]] = [
        (fold, role, result.frames(fold, role)) for fold in range(result.folds) for role in ("train", "val", "buffer")]
    groups.append((None, "test", result.frames(0, "test")))
    rows = []
    for fold, role, frames in groups:
        pixels = {c: 0 for c in classes}
        present = {c: 0 for c in classes}
        for key in frames:
            for name, area in areas.get(key, {}).items():
                pixels[name] += area
                present[name] += 1
        fraction = {c: present[c] / len(frames) if frames else 0.0 for c in classes}
        rows.append(BalanceRow(fold, role, len(frames), pixels, fraction))
    return BalanceReport(classes, rows, _warnings(result, classes, rows))


def _warnings(result: SplitResult, classes: list[str], rows: list[BalanceRow]) -> list[str]:
    warnings = []
    fold_rows = [r for r in rows if r.fold is not None]
    used = {c for r in fold_rows for c in classes if r.pixels[c] > 0}
    for c in classes:
        if c not in used:
            warnings.append(f"class {c!r} has no annotations outside the test runs")
    for row in fold_rows:
        if row.role in ("train", "val"):
            missing = [c for c in classes if c in used and row.pixels[c] == 0]
            if missing:
                name = "validation" if row.role == "val" else "training"
                warnings.append(f"fold {row.fold}: {name} set has no {', '.join(map(repr, missing))}")
    split_runs = set(result.runs())
    for run in result.plan.test_runs:
        if run not in split_runs:
            warnings.append(f"test run {run!r} has no annotated frames")
    return warnings
