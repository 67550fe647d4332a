"""The project store's classes: their names, colours, drawing priority and how they move between frames."""

from __future__ import annotations

from labeling.errors import BarnlabError
from labeling.project_backend import Backend
from labeling.project_records import ClassInfo

DEFAULT_CLASSES = (("cow", "#e6194b", 2), ("silage", "#3cb44b", 1))
# How a class moves between frames: "moving" objects are propagated by prompting the
# segmenter, "static" ones by warping through depth and the camera pose.
MOTIONS = ("moving", "static")
STATIC_DEFAULT_CLASSES = ("silage",)


class ClassStore:
    """The class part of :class:`labeling.project.Project` (which provides ``_db``, ``_transaction`` and ``label``)."""

    def classes(self) -> list[ClassInfo]:
        """Classes in label-index order (index 1, 2, ...; 0 is the implicit background)."""
        return [ClassInfo(*r) for r in self._db.execute(
            "SELECT id, name, color, priority, motion FROM classes ORDER BY id")]

    def class_info(self, name: str) -> ClassInfo:
        for info in self.classes():
            if info.name == name:
                return info
        known = ", ".join(c.name for c in self.classes())
        raise BarnlabError(f"{self.label}: no class named {name!r} (classes: {known})")

    def add_class(self, name: str, color: str, priority: int, motion: str = "moving") -> ClassInfo:
        check_motion(motion)
        with self._transaction() as db:
            if db.execute("SELECT 1 FROM classes WHERE name = ?", (name,)).fetchone():
                raise BarnlabError(f"a class named {name!r} already exists")
            db.execute("INSERT INTO classes (name, color, priority, motion) VALUES (?, ?, ?, ?)",
                       (name, color, priority, motion))
        return self.class_info(name)

    def update_class(self, name: str, *, new_name: str | None = None, color: str | None = None,
                     priority: int | None = None, motion: str | None = None) -> ClassInfo:
        if motion is not None:
            check_motion(motion)
        with self._transaction() as db:  # read, name check and update in one transaction: no other writer between
            info = self.class_info(name)
            if new_name and new_name != name and db.execute("SELECT 1 FROM classes WHERE name = ?",
                                                            (new_name,)).fetchone():
                raise BarnlabError(f"a class named {new_name!r} already exists")
            db.execute("UPDATE classes SET name = ?, color = ?, priority = ?, motion = ? WHERE id = ?",
                       (new_name or info.name, color or info.color,
                        info.priority if priority is None else priority, motion or info.motion, info.id))
        return self.class_info(new_name or info.name)


def add_default_classes(db: Backend) -> None:
    """Insert the classes a new project starts with."""
    db.executemany("INSERT INTO classes (name, color, priority) VALUES (?, ?, ?)", DEFAULT_CLASSES)
    db.executemany("UPDATE classes SET motion = 'static' WHERE name = ?", [(name,) for name in STATIC_DEFAULT_CLASSES])


def check_motion(motion: str) -> None:
    if motion not in MOTIONS:
        raise BarnlabError(f"unknown class motion {motion!r}; use one of {', '.join(MOTIONS)}")
