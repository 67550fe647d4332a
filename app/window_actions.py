"""Building the window's actions, menus and toolbar from the action table (:data:`app.actions.ACTIONS`)."""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtGui import QAction, QActionGroup, QKeySequence
from PySide6.QtWidgets import QLabel, QSlider, QSpinBox, QToolBar

from app.actions import ACTIONS, MENU_ORDER, menu_layout, slot_of, toolbar_sections
from app.canvas import TOOLS
from app.class_menu import ClassMenu
from app.segmenter_menu import SegmenterMenu


def build_actions(window) -> None:
    """One QAction per table row with a slot (and Class 1–9), in ``window.actions_by_name``."""
    for action in ACTIONS:
        if action.id == "class.select":
            for number, key in enumerate(action.keys, start=1):
                _add_action(window, f"class.select.{number}", f"Class {number}", (key,),
                            lambda n=number: window.class_menu.select_number(n))
        elif action.slot is not None:
            _add_action(window, action.id, action.text, action.keys, slot_of(window, action)).setCheckable(
                action.checkable)
    actions = window.actions_by_name
    # Tab picks a mask only while the frame has the keyboard focus; elsewhere (the 3D tab's form) it moves it
    actions["edit.next_choice"].setShortcutContext(Qt.ShortcutContext.WidgetShortcut)
    window.canvas.addAction(actions["edit.next_choice"])
    tools = QActionGroup(window)
    for tool in TOOLS:
        tools.addAction(actions[f"tool.{tool}"])
    actions["view.masks"].setChecked(True)
    undo, redo = actions["edit.undo"], actions["edit.redo"]
    window.editor.undo_stack.canUndoChanged.connect(undo.setEnabled)
    window.editor.undo_stack.canRedoChanged.connect(redo.setEnabled)
    undo.setEnabled(False)
    redo.setEnabled(False)


def _add_action(window, name: str, text: str, keys: tuple[str, ...], slot) -> QAction:
    action = QAction(text, window)
    action.setShortcuts([QKeySequence(k) for k in keys])
    action.setShortcutContext(Qt.ShortcutContext.WindowShortcut)
    action.triggered.connect(lambda _checked=False: slot())
    window.addAction(action)
    window.actions_by_name[name] = action
    return action


def build_menus(window) -> None:
    """The menu bar in :data:`MENU_ORDER`, in ``window.menus`` by lower-case title, with the filled-on-open menus."""
    a = window.actions_by_name
    for title in MENU_ORDER:
        menu = window.menuBar().addMenu(f"&{title}")
        window.menus[title.lower()] = menu
        for name in menu_layout(title):
            menu.addSeparator() if name is None else menu.addAction(a[name])
    window.menus["view"].addSeparator()  # the docks' toggles follow
    window.projects.add_recent_menu(window.menus["project"], a["project.import"])
    window.class_menu = ClassMenu(window.menus["classes"], window)
    window.segmenter_menu = SegmenterMenu(window.menus["segmenter"], window)
    window.menus["help"].addAction("Open &demo project", window.projects.open_demo)
    window.menus["help"].addAction("&About barnlab", window.about)


def build_toolbar(window) -> QToolBar:
    """The Tools toolbar: the table's buttons by section, the brush radius and the mask opacity between them."""
    bar = QToolBar("Tools")
    bar.setObjectName("toolsBar")
    bar.setMovable(False)
    bar.setToolButtonStyle(Qt.ToolButtonStyle.ToolButtonTextOnly)
    window.radius = QSpinBox()
    window.radius.setRange(1, 200)
    window.radius.setValue(8)
    window.radius.setSuffix(" px")
    window.radius.setFocusPolicy(Qt.FocusPolicy.ClickFocus)
    window.radius.valueChanged.connect(window.radius_changed)
    window.radius.editingFinished.connect(window.canvas.setFocus)  # back to the keyboard shortcuts
    window.opacity_slider = QSlider(Qt.Orientation.Horizontal)
    window.opacity_slider.setRange(0, 100)
    window.opacity_slider.setValue(round(window.opacity * 100))
    window.opacity_slider.setFixedWidth(120)
    window.opacity_slider.setFocusPolicy(Qt.FocusPolicy.NoFocus)
    window.opacity_slider.valueChanged.connect(window.opacity_changed)
    widgets = {0: ("  Radius ", window.radius), 2: ("  Opacity ", window.opacity_slider)}
    for section, actions in enumerate(toolbar_sections()):
        if section:
            bar.addSeparator()
        for action in actions:
            button = window.actions_by_name[action.id]
            button.setIconText(action.toolbar[1])
            keys = button.shortcut().toString(QKeySequence.SequenceFormat.NativeText)
            button.setToolTip(f"{button.text()} ({keys})")
            bar.addAction(button)
        if section in widgets:
            text, widget = widgets[section]
            bar.addWidget(QLabel(text))
            bar.addWidget(widget)
    window.addToolBar(bar)
    return bar
