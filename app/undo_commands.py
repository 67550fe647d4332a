"""Undoable edits. Each command calls Project methods through the editor and shows the frame it touches."""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import numpy as np
from PySide6.QtGui import QUndoCommand

from labeling.actions import Accepted, accept_proposal, delete_annotation, frame_status, redo_accept, undo_accept
from labeling.editor_state import PromptEdit, PromptState
from labeling.errors import BarnlabError
from labeling.project import Annotation
from labeling.segmenters.base import Proposal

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
    """A prompt change (point, box, mask choice, clear) or a brush stroke on the pending proposal: one
    :class:`labeling.editor_state.PromptEdit` on the frame it was made on."""

    def __init__(self, editor: "LabelEditor", edit: PromptEdit):
        super().__init__(edit.text)
        self.editor = editor
        self.where = (editor.run.name, editor.index)
        self.before = editor.editing.prompt_state()
        self.edit = edit

    def redo(self) -> None:
        self.editor.show_frame(*self.where)
        self.editor.set_prompt_state(self.edit.after, recompute=self.edit.recompute)

    def undo(self) -> None:
        self.editor.show_frame(*self.where)
        self.editor.set_prompt_state(self.before)


@stored
class AddAnnotationCommand(QUndoCommand):
    """Accept the proposal into a class (:func:`labeling.actions.accept_proposal`); undo takes it back."""

    def __init__(self, editor: "LabelEditor", class_name: str, proposal: Proposal):
        super().__init__(f"Accept {class_name}")
        self.editor = editor
        self.where = (editor.run.name, editor.index)
        self.class_name, self.proposal = class_name, proposal
        self.prompt_state = editor.editing.prompt_state()
        self.accepted: Accepted | None = None

    def redo(self) -> None:
        project = self.editor.project
        self.editor.show_frame(*self.where)
        if self.accepted is None:
            self.accepted = accept_proposal(project, *self.where, self.class_name, self.proposal,
                                            self.prompt_state.prompts, self.editor.segmenter_name)
        else:
            self.accepted = redo_accept(project, self.accepted)
        self.editor.set_prompt_state(PromptState())
        self.editor.annotations_changed(select=self.accepted.annotation.id)

    def undo(self) -> None:
        self.editor.show_frame(*self.where)
        undo_accept(self.editor.project, self.accepted)
        self.editor.set_prompt_state(self.prompt_state)
        self.editor.annotations_changed()


@stored
class DeleteAnnotationCommand(QUndoCommand):
    def __init__(self, editor: "LabelEditor", annotation: Annotation):
        super().__init__(f"Delete {annotation.class_name}")
        self.editor = editor
        self.annotation = annotation

    def redo(self) -> None:
        a = self.annotation
        self.editor.show_frame(a.run, a.frame_index)
        delete_annotation(self.editor.project, a.run, a.frame_index, a.id)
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
        self.old = frame_status(editor.project, *self.where)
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
