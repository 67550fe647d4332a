"""What an export writes: the annotated frames with their annotations, grouped into fold and role parts."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from labeling.project import Annotation, ClassInfo
from labeling.splits import load_split


@dataclass(frozen=True)
class ExportFrame:
    run: str
    index: int
    timestamp: float
    color_path: Path
    width: int
    height: int
    annotations: tuple[Annotation, ...]


@dataclass(frozen=True)
class ExportPart:
    """Frames of one fold and role (train, val); ``fold`` is None for ``test`` and for ``all`` (no split)."""

    fold: int | None
    role: str
    frames: list[ExportFrame]


@dataclass(frozen=True)
class ExportSet:
    classes: list[ClassInfo]
    frames: list[ExportFrame]
    parts: list[ExportPart]
    split_name: str | None
    split_params: dict | None
    not_in_split: int  # annotated frames the split does not cover (annotated after it was planned)


def collect(project, split: str | None = None) -> ExportSet:
    """Every annotated frame (or every frame of ``split``) with its annotations and its parts."""
    by_frame: dict[tuple[str, int], list[Annotation]] = {}
    for a in project.iter_annotations():
        by_frame.setdefault((a.run, a.frame_index), []).append(a)
    refs = {}
    for info in project.runs():
        run = project.run(info.name)
        k = run.intrinsics
        refs.update({(info.name, f.index): (f, k.width, k.height) for f in run.frames})

    def frame(key: tuple[str, int]) -> ExportFrame:
        ref, width, height = refs[key]
        return ExportFrame(key[0], key[1], ref.timestamp, ref.color_path, width, height,
                           tuple(by_frame.get(key, ())))

    if split is None:
        frames = [frame(key) for key in by_frame]
        return ExportSet(project.classes(), frames, [ExportPart(None, "all", frames)], None, None, 0)
    result = load_split(project, split)
    frames = {key: frame(key) for key in result.roles}
    parts = [ExportPart(fold, role, [frames[key] for key in result.frames(fold, role)])
             for fold in range(result.folds) for role in ("train", "val")]
    test = result.frames(0, "test")
    if test:
        parts.append(ExportPart(None, "test", [frames[key] for key in test]))
    not_in_split = sum(1 for key in by_frame if key not in frames)
    return ExportSet(project.classes(), list(frames.values()), parts, split, result.params, not_in_split)
