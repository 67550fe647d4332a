"""Undoable edits. Each command calls Project methods through the editor and shows the frame it touches."""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import numpy as np
from PySide6.QtGui import QUndoCommand

from labeling.errors import BarnlabError
from labeling.project import Annotation
from labeling.segmenters.base import Prompts, Proposal

if TYPE_CHECKING:
    from app.label_editor import LabelEditor


def stored(command: type[QUndoCommand]) -> type[QUndoCommand]:
    """Let ``command``'s redo and undo fail cleanly: a BarnlabError from the store (a read-only project, a full
    disk; the store rolled the change back) is shown in a dialog and drops the command from the undo stack."""
    def guard(step):
        @functools.wraps(step)
        def run(self) -> None:
            try:
                step(self)
            except BarnlabError as exc:
                self.setObsolete(True)
                self.editor.error.emit(exc)
        return run

    command.redo, command.undo = guard(command.redo), guard(command.undo)
    return command


class PromptCommand(QUndoCommand):
    """A prompt change (point, box, mask choice, clear) or a brush stroke on the pending proposal.

    ``previous`` is the proposal the new one refines from; with ``recompute`` ``proposal`` is shown until
    the new one arrives (None: ``previous`` is).
    """

    def __init__(self, editor: "LabelEditor", text: str, prompts: Prompts, proposal: Proposal | None,
                 recompute: bool, previous: Proposal | None = None):
        super().__init__(text)
        self.editor = editor
        self.where = (editor.run.name, editor.index)
        self.before = editor.prompt_state()
        self.after = (prompts, proposal, previous)
        self.recompute = recompute

    def redo(self) -> None:
        self.editor.show_frame(*self.where)
        self.editor.set_prompt_state(*self.after, recompute=self.recompute)

    def undo(self) -> None:
        self.editor.show_frame(*self.where)
        self.editor.set_prompt_state(*self.before, recompute=False)


@stored
class AddAnnotationCommand(QUndoCommand):
    """Accept a mask into a class: add on first redo, restore on later redos, delete on undo."""

    def __init__(self, editor: "LabelEditor", class_name: str, mask: np.ndarray, source: str):
        super().__init__(f"Accept {class_name}")
        self.editor = editor
        self.where = (editor.run.name, editor.index)
        self.class_name, self.mask, self.source = class_name, mask, source
        self.prompt_state = editor.prompt_state()
        self.old_status = editor.project.frame_statuses(editor.run.name).get(editor.index, "todo")
        self.annotation: Annotation | None = None

    def redo(self) -> None:
        project = self.editor.project
        self.editor.show_frame(*self.where)
        if self.annotation is None:
            self.annotation = project.add_annotation(*self.where, self.class_name, self.mask, self.source,
                                                     self.prompt_state[0].to_json())
        else:
            project.restore_annotation(self.annotation)
        if self.old_status == "todo":
            project.set_frame_status(*self.where, "in_progress")
        self.editor.set_prompt_state(Prompts(), None, recompute=False)
        self.editor.annotations_changed(select=self.annotation.id)

    def undo(self) -> None:
        self.editor.show_frame(*self.where)
        self.editor.project.delete_annotation(self.annotation.id)
        self.editor.project.set_frame_status(*self.where, self.old_status)
        self.editor.set_prompt_state(*self.prompt_state, recompute=False)
        self.editor.annotations_changed()


@stored
class DeleteAnnotationCommand(QUndoCommand):
    def __init__(self, editor: "LabelEditor", annotation: Annotation):
        super().__init__(f"Delete {annotation.class_name}")
        self.editor = editor
        self.annotation = annotation

    def redo(self) -> None:
        self.editor.show_frame(self.annotation.run, self.annotation.frame_index)
        self.editor.project.delete_annotation(self.annotation.id)
        self.editor.annotations_changed()

    def undo(self) -> None:
        self.editor.show_frame(self.annotation.run, self.annotation.frame_index)
        self.annotation = self.editor.project.restore_annotation(self.annotation)
        self.editor.annotations_changed(select=self.annotation.id)


@stored
class UpdateAnnotationCommand(QUndoCommand):
    """A brush or eraser stroke on an accepted annotation."""

    def __init__(self, editor: "LabelEditor", annotation: Annotation, mask: np.ndarray, text: str):
        super().__init__(text)
        self.editor = editor
        self.old = annotation
        self.mask = mask

    def _apply(self, mask, source: str) -> None:
        self.editor.show_frame(self.old.run, self.old.frame_index)
        self.editor.project.update_annotation(self.old.id, mask, source=source)
        self.editor.annotations_changed(select=self.old.id)

    def redo(self) -> None:
        self._apply(self.mask, "manual")

    def undo(self) -> None:
        self._apply(self.old.rle, self.old.source)


@stored
class FrameStatusCommand(QUndoCommand):
    def __init__(self, editor: "LabelEditor", status: str):
        super().__init__(f"Mark frame {status}")
        self.editor = editor
        self.where = (editor.run.name, editor.index)
        self.old = editor.project.frame_statuses(editor.run.name).get(editor.index, "todo")
        self.new = status

    def redo(self) -> None:
        self.editor.project.set_frame_status(*self.where, self.new)
        self.editor.states_changed()

    def undo(self) -> None:
        self.editor.project.set_frame_status(*self.where, self.old)
        self.editor.states_changed()


@stored
class PropagationCommand(QUndoCommand):
    """A propagation's edit (already stored when pushed): undo deletes what it created and restores what it
    replaced, redo the reverse."""

    def __init__(self, editor: "LabelEditor", created: list[Annotation], replaced: list[Annotation], text: str):
        super().__init__(text)
        self.editor = editor
        self.created, self.replaced = created, replaced
        self._stored = True

    def _swap(self, remove: list[Annotation], restore: list[Annotation]) -> None:
        for annotation in remove:
            self.editor.project.delete_annotation(annotation.id)
        for annotation in restore:
            self.editor.project.restore_annotation(annotation)
        self.editor.annotations_changed()

    def redo(self) -> None:
        if not self._stored:
            self._swap(self.replaced, self.created)
            self._stored = True
        else:
            self.editor.annotations_changed()

    def undo(self) -> None:
        self._swap(self.created, self.replaced)
        self._stored = False
