"""The one table of the window's actions: the menus, the toolbar, the shortcuts and Help -> Shortcuts come from it."""

from __future__ import annotations

import functools
from dataclasses import dataclass


@dataclass(frozen=True)
class Action:
    """One user action. ``slot`` is a dotted attribute path from the window (``"editor.accept"``), called with
    ``args``; None for a help row that is no action (the mouse). ``menu`` is ``(menu, section)``: a separator
    goes between sections, in the order of :data:`MENU_ORDER`. ``toolbar`` is ``(section, button text)``."""

    id: str
    text: str  # menu text and help description
    keys: tuple[str, ...]  # QKeySequence strings; the first is shown in menus
    group: str  # the heading in Help -> Shortcuts
    slot: str | None = None
    args: tuple = ()
    menu: tuple[str, int] | None = None
    toolbar: tuple[int, str] | None = None
    checkable: bool = False


A = Action
ACTIONS: tuple[Action, ...] = (
    A("project.new", "New project…", ("Ctrl+N",), "Project", "projects.new", menu=("Project", 0)),
    A("project.open", "Open project…", ("Ctrl+O",), "Project", "projects.choose", menu=("Project", 0)),
    A("project.open_shared", "Open shared project…", ("Ctrl+Shift+O",), "Project", "projects.choose_shared",
      menu=("Project", 0)),
    A("project.import", "Import run…", ("Ctrl+I",), "Project", "projects.import_run", menu=("Project", 1)),
    A("project.user", "Your name…", (), "Project", "team.ask_name", menu=("Project", 1)),
    A("project.delete_run", "Delete run…", ("Ctrl+Shift+Del",), "Project", "projects.delete_run", menu=("Project", 1)),
    A("project.quit", "Quit", ("Ctrl+Q",), "Project", "close", menu=("Project", 2)),
    A("frame.prev", "Previous frame", ("A", "Left"), "Frames", "editor.step", (-1,), menu=("Frame", 0)),
    A("frame.next", "Next frame", ("D", "Right"), "Frames", "editor.step", (1,), menu=("Frame", 0)),
    A("frame.next_unlabeled", "Next unlabeled frame nobody else has open", ("Space",), "Frames",
      "team.next_unlabeled", menu=("Frame", 0)),
    A("frame.done", "Mark frame done", ("F",), "Frames", "editor.set_status", ("done",), menu=("Frame", 1)),
    A("frame.skip", "Mark frame skipped", ("S",), "Frames", "editor.set_status", ("skipped",), menu=("Frame", 1)),
    A("tool.points", "Points tool (left click +, right or Shift+click −, drag = box)", ("P",), "Tools", "set_tool",
      ("points",), ("Tools", 0), (0, "Points"), True),
    A("tool.box", "Box tool", ("R",), "Tools", "set_tool", ("box",), ("Tools", 0), (0, "Box"), True),
    A("tool.brush", "Brush tool", ("B",), "Tools", "set_tool", ("brush",), ("Tools", 0), (0, "Brush"), True),
    A("tool.eraser", "Eraser tool", ("E",), "Tools", "set_tool", ("eraser",), ("Tools", 0), (0, "Eraser"), True),
    A("tool.smaller", "Smaller brush", ("[",), "Tools", "scale_brush", (1 / 1.25,), ("Tools", 1)),
    A("tool.larger", "Larger brush", ("]",), "Tools", "scale_brush", (1.25,), ("Tools", 1)),
    A("edit.accept", "Accept proposal into the current class", ("Return", "Enter"), "Edit", "editor.accept",
      menu=("Edit", 1), toolbar=(1, "Accept")),
    A("edit.clear", "Clear prompts and proposal", ("Esc",), "Edit", "editor.clear_prompts", menu=("Edit", 1),
      toolbar=(1, "Clear")),
    A("edit.next_choice", "Next mask choice for the same prompts", ("Tab",), "Edit", "editor.next_choice",
      menu=("Edit", 1)),
    A("edit.select_next", "Select the next mask on this frame", ("N",), "Edit", "editor.select_next_annotation",
      menu=("Edit", 1)),
    A("edit.delete", "Delete selected (or hovered) annotation", ("Del", "Backspace"), "Edit", "delete_annotation",
      menu=("Edit", 1)),
    A("edit.propagate", "Propagate this frame's masks to the next frame", ("G",), "Edit", "editor.propagate",
      menu=("Edit", 2), toolbar=(1, "Propagate")),
    A("edit.undo", "Undo", ("Ctrl+Z",), "Edit", "editor.undo_stack.undo", menu=("Edit", 0), toolbar=(1, "Undo")),
    A("edit.redo", "Redo", ("Ctrl+Shift+Z", "Ctrl+Y"), "Edit", "editor.undo_stack.redo", menu=("Edit", 0),
      toolbar=(1, "Redo")),
    A("class.select", "Select class 1–9", tuple(str(i) for i in range(1, 10)), "Classes", "select_class_number"),
    A("view.depth", "Toggle depth view", ("V",), "View", "toggle_depth", menu=("View", 0), toolbar=(2, "Depth"),
      checkable=True),
    A("view.masks", "Show or hide masks", ("H",), "View", "toggle_masks", menu=("View", 0), checkable=True),
    A("view.less_opaque", "Masks more transparent", (",",), "View", "change_opacity", (-10,), ("View", 0)),
    A("view.more_opaque", "Masks more opaque", (".",), "View", "change_opacity", (10,), ("View", 0)),
    A("view.fit", "Fit frame to window", ("Ctrl+0",), "View", "canvas.fit", menu=("View", 0)),
    A("view.zoom", "Zoom (wheel), pan (middle drag or Ctrl+drag)", (), "View"),
    A("help.shortcuts", "Keyboard shortcuts", ("F1",), "Help", "show_shortcuts", menu=("Help", 0)),
)
del A

MENU_ORDER = ("Project", "Edit", "Frame", "Tools", "Classes", "Segmenter", "View", "Help")
BY_ID = {a.id: a for a in ACTIONS}


def keys_text(action: Action) -> str:
    """Human-readable key list, e.g. ``"A / Left"``; digit ranges as ``"1–9"``."""
    if action.id == "class.select":
        return "1–9"
    return " / ".join(action.keys) if action.keys else "mouse"


def slot_of(window, action: Action):
    """The callable that ``action`` triggers on ``window``."""
    target = functools.reduce(getattr, action.slot.split("."), window)
    return functools.partial(target, *action.args) if action.args else target


def menu_layout(title: str) -> list[str | None]:
    """The action ids of menu ``title`` in table order, None where a separator goes (between sections)."""
    items: list[str | None] = []
    entries = sorted((a.menu[1], i, a.id) for i, a in enumerate(ACTIONS) if a.menu and a.menu[0] == title)
    for position, (section, _i, action_id) in enumerate(entries):
        if position and section != entries[position - 1][0]:
            items.append(None)
        items.append(action_id)
    return items


def toolbar_sections() -> list[list[Action]]:
    """The toolbar's buttons by section (the window adds its widgets after them and separators between)."""
    count = 1 + max(a.toolbar[0] for a in ACTIONS if a.toolbar)
    return [[a for a in ACTIONS if a.toolbar and a.toolbar[0] == section] for section in range(count)]
