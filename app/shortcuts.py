"""The one table of keyboard shortcuts: the window builds its actions from it, Help -> Shortcuts lists it."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Shortcut:
    name: str  # action id used by the window
    text: str  # menu text and help description
    keys: tuple[str, ...]  # QKeySequence strings; the first is shown in menus
    group: str


SHORTCUTS: tuple[Shortcut, ...] = (
    Shortcut("project.new", "New project…", ("Ctrl+N",), "Project"),
    Shortcut("project.open", "Open project…", ("Ctrl+O",), "Project"),
    Shortcut("project.import", "Import run…", ("Ctrl+I",), "Project"),
    Shortcut("project.quit", "Quit", ("Ctrl+Q",), "Project"),
    Shortcut("frame.prev", "Previous frame", ("A", "Left"), "Frames"),
    Shortcut("frame.next", "Next frame", ("D", "Right"), "Frames"),
    Shortcut("frame.next_unlabeled", "Next unlabeled frame", ("Space",), "Frames"),
    Shortcut("frame.done", "Mark frame done", ("F",), "Frames"),
    Shortcut("frame.skip", "Mark frame skipped", ("S",), "Frames"),
    Shortcut("tool.points", "Points tool (left click +, right or Shift+click −, drag = box)", ("P",), "Tools"),
    Shortcut("tool.box", "Box tool", ("R",), "Tools"),
    Shortcut("tool.brush", "Brush tool", ("B",), "Tools"),
    Shortcut("tool.eraser", "Eraser tool", ("E",), "Tools"),
    Shortcut("tool.smaller", "Smaller brush", ("[",), "Tools"),
    Shortcut("tool.larger", "Larger brush", ("]",), "Tools"),
    Shortcut("edit.accept", "Accept proposal into the current class", ("Return", "Enter"), "Edit"),
    Shortcut("edit.clear", "Clear prompts and proposal", ("Esc",), "Edit"),
    Shortcut("edit.next_choice", "Next mask choice for the same prompts", ("Tab",), "Edit"),
    Shortcut("edit.select_next", "Select the next mask on this frame", ("N",), "Edit"),
    Shortcut("edit.delete", "Delete selected (or hovered) annotation", ("Del", "Backspace"), "Edit"),
    Shortcut("edit.propagate", "Propagate this frame's masks to the next frame", ("G",), "Edit"),
    Shortcut("edit.undo", "Undo", ("Ctrl+Z",), "Edit"),
    Shortcut("edit.redo", "Redo", ("Ctrl+Shift+Z", "Ctrl+Y"), "Edit"),
    Shortcut("class.select", "Select class 1–9", tuple(str(i) for i in range(1, 10)), "Classes"),
    Shortcut("view.depth", "Toggle depth view", ("V",), "View"),
    Shortcut("view.masks", "Show or hide masks", ("H",), "View"),
    Shortcut("view.less_opaque", "Masks more transparent", (",",), "View"),
    Shortcut("view.more_opaque", "Masks more opaque", (".",), "View"),
    Shortcut("view.fit", "Fit frame to window", ("Ctrl+0",), "View"),
    Shortcut("view.zoom", "Zoom (wheel), pan (middle drag or Ctrl+drag)", (), "View"),
    Shortcut("help.shortcuts", "Keyboard shortcuts", ("F1",), "Help"),
)

BY_NAME = {s.name: s for s in SHORTCUTS}


def keys_text(shortcut: Shortcut) -> str:
    """Human-readable key list, e.g. ``"A / Left"``; digit ranges as ``"1–9"``."""
    if shortcut.name == "class.select":
        return "1–9"
    return " / ".join(shortcut.keys) if shortcut.keys else "mouse"
