"""The Label tab's Qt adapter: project, run, frame, undo stack and background work around the Qt-free
:class:`labeling.editor_state.EditorState` (prompts, proposal, choice, the frame's annotations and selection).

Widgets call its methods and redraw on its signals; the state decides, the pixel work is done by labeling/.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Collection

import numpy as np
from PySide6.QtCore import QObject, Signal
from PySide6.QtGui import QUndoStack

from app import propagation_job
from app.embedding_prefetch import EmbeddingPrefetcher
from app.frame_prefetch import FramePrefetcher
from app.undo_commands import (AddAnnotationCommand, DeleteAnnotationCommand, FrameStatusCommand,
                               PromptCommand, UpdateAnnotationCommand)
from app.workers import Task, TaskRunner
from labeling.editor_state import EditorState, MaskEdit, PromptEdit, PromptState, ProposalRequest, Refused
from labeling.errors import BarnlabError, Cancelled
from labeling.frame_annotations import drawing_order
from labeling.frame_state import frame_states, next_unlabeled, stepped
from labeling.project import Annotation, ClassInfo, Project
from labeling.run import Frame, Run
from labeling.segmenters.base import Proposal, Segmenter
from labeling.segmenters.cache import EmbeddingCache

UNDO_LIMIT = 200


def _editing(name: str) -> property:
    return property(lambda self: getattr(self.editing, name), doc=f"``editing.{name}`` (read-only).")


class LabelEditor(QObject):
    projectChanged = Signal()
    runChanged = Signal()
    frameChanged = Signal()
    annotationsChanged = Signal()  # the current frame's masks (or the selection) changed
    hoverChanged = Signal()  # another annotation (or none) is under the cursor
    countsChanged = Signal()  # annotations were added or removed: labeled counts changed
    proposalChanged = Signal()
    statesChanged = Signal()
    classChanged = Signal()
    segmenterChanged = Signal()
    embeddingProgress = Signal(int, int, str)  # frames of the run with a cached embedding, labeling frames, time left
    busy = Signal(str, int, int)  # background job text, done, total (0: finished, -1: no progress known yet)
    error = Signal(object)
    message = Signal(str)

    def __init__(self, parent: QObject | None = None):
        super().__init__(parent)
        self.undo_stack = QUndoStack(self)
        self.undo_stack.setUndoLimit(UNDO_LIMIT)
        self.embedder = EmbeddingPrefetcher(self)  # embeds the whole run in the background
        self.embedder.progress.connect(self.embeddingProgress)
        self.embedder.failed.connect(self._background_failed)
        self.proposer = TaskRunner(1, self)
        self.jobs = TaskRunner(1, self)
        self.frames = FramePrefetcher(self)  # decoded frames, and the current frame's neighbours in the background
        self.project: Project | None = None
        self.run: Run | None = None
        self.order: list[int] = []  # labeling frame indices of the run
        self.states: dict[int, str] = {}
        self.index: int | None = None
        self.frame: Frame | None = None
        self.editing = EditorState()
        self.class_name: str | None = None
        self.radius = 8
        self.segmenter: Segmenter | None = None
        self.segmenter_name = "builtin"
        self.models_dir: Path | None = None
        self.cache: EmbeddingCache | None = None
        self._reported: set[str] = set()
        self.stopped = False

    # ----- project, segmenter, run --------------------------------------------

    def set_project(self, project: Project | None) -> None:
        self.cancel_background()
        if self.project is not None:
            self.project.close()
        self.project, self.run, self.index, self.frame = project, None, None, None
        self.frames.open(None)
        self.order, self.states = [], {}
        self.editing.step_to_frame(None, [])
        self.undo_stack.clear()
        classes = self.classes()
        self.class_name = classes[0].name if classes else None
        self._make_cache()
        self.projectChanged.emit()
        self.classChanged.emit()
        runs = project.runs() if project else []
        if runs:
            self.open_run(runs[0].name)
        else:
            self.runChanged.emit()
            self.frameChanged.emit()
            self.embedder.open(None, None, [])

    def set_segmenter(self, segmenter: Segmenter, name: str, models_dir: Path | None) -> None:
        self.embedder.stop()
        self.segmenter, self.segmenter_name, self.models_dir = segmenter, name, models_dir
        self._make_cache()
        self.segmenterChanged.emit()
        if self.run is not None:
            self.embedder.open(self.cache, self.run, self.order)
            self._prefetch()
        self._request_proposal(self.editing.request(self.editing.proposal))

    def _make_cache(self) -> None:
        self.cache = None
        if self.project is not None and self.segmenter is not None:
            # a frame that cannot be cached (full disk, read-only project) is still labeled; the status bar says so
            self.cache = EmbeddingCache(self.project.cache_dir, self.segmenter, on_write_error=self.message.emit)

    def classes(self) -> list[ClassInfo]:
        return self.project.classes() if self.project else []

    def select_class(self, name: str) -> None:
        self.class_name = name
        self.classChanged.emit()
        self.proposalChanged.emit()

    def open_run(self, name: str) -> None:
        self.run = self.project.run(name)
        self.frames.open(self.run)
        self.order = [f.index for f in self.run.labeling_frames()]
        self.states = frame_states(self.project, name)
        self.index = None
        self.embedder.open(self.cache, self.run, self.order)
        self.runChanged.emit()
        self.statesChanged.emit()
        if self.order:
            start = next((i for i in self.order if self.states[i] == "todo"), self.order[0])
            self.go_to(start)

    # ----- frames --------------------------------------------------------

    def go_to(self, index: int) -> None:
        """Show frame ``index`` (prompts are cleared); an unreadable frame is reported and shown empty."""
        self.index = index
        try:
            self.frame = self.frames.get(self.run, index)
        except BarnlabError as exc:
            self.frame = None
            self.error.emit(exc)
        self.editing.step_to_frame(None if self.frame is None else self.frame.color.shape[:2],
                                 self._frame_annotations())
        self.frameChanged.emit()
        self.annotationsChanged.emit()
        self.proposalChanged.emit()
        self.frames.around(self.order, index)
        self._prefetch()

    def show_frame(self, run_name: str, index: int) -> None:
        """Make ``index`` of ``run_name`` the current frame unless it already is (used by undo)."""
        if self.run is None or self.run.name != run_name:
            self.open_run(run_name)
        if self.index != index:
            self.go_to(index)

    def step(self, delta: int) -> None:
        if self.order:
            self.go_to(stepped(self.order, self.index, delta))

    def go_next_unlabeled(self, taken: Collection[int] = ()) -> None:
        target = next_unlabeled(self.states, self.index, taken)
        if target is None:
            self.message.emit("Every frame of this run is labeled, done or skipped")
        else:
            self.go_to(target)

    def set_status(self, status: str) -> None:
        if self.index is not None:
            self.undo_stack.push(FrameStatusCommand(self, status))

    def states_changed(self) -> None:
        self.states = frame_states(self.project, self.run.name)
        self.statesChanged.emit()

    # ----- annotations ---------------------------------------------------

    prompts, proposal = _editing("prompts"), _editing("proposal")
    annotations, masks = _editing("annotations"), _editing("masks")
    selected_id, hovered_id = _editing("selected_id"), _editing("hovered_id")

    def _frame_annotations(self) -> list[Annotation]:
        return drawing_order(self.project, self.run.name, self.index) if self.index is not None else []

    def annotations_changed(self, select: int | None = None) -> None:
        self.editing.set_annotations(self._frame_annotations(), select)
        self.annotationsChanged.emit()
        self.countsChanged.emit()
        self.states_changed()

    def _colors(self) -> dict[str, str]:
        return {c.name: c.color for c in self.classes()}

    def overlay(self, opacity: float, hidden: set[str]) -> np.ndarray | None:
        """RGBA image of the current frame's visible annotations, or None when there is no frame."""
        return self.editing.overlay(self._colors(), opacity, hidden)

    def annotation_at(self, x: float, y: float, hidden: set[str]) -> Annotation | None:
        return self.editing.annotation_at(x, y, hidden)

    def hover(self, annotation: Annotation | None) -> None:
        """Note the annotation under the cursor (what Del acts on when nothing is selected)."""
        if self.editing.hover(annotation):
            self.hoverChanged.emit()

    def hover_overlay(self, hidden: set[str]) -> np.ndarray | None:
        """RGBA image with the bright outline of the annotation under the cursor, or None."""
        return self.editing.hover_overlay(self._colors(), hidden)

    def selected_annotation(self) -> Annotation | None:
        return self.editing.selected()

    def select_annotation(self, annotation_id: int | None) -> None:
        self.editing.select(annotation_id)
        self.annotationsChanged.emit()

    def select_next_annotation(self) -> None:
        """Select the frame's masks in turn, topmost first (for the brush, eraser and Del by keyboard)."""
        if self.editing.select_next():
            self.annotationsChanged.emit()

    def delete(self, annotation: Annotation | None) -> None:
        if annotation is None:
            self.message.emit("No annotation selected or under the cursor")
            return
        self.undo_stack.push(DeleteAnnotationCommand(self, annotation))

    def accept(self) -> None:
        proposal = self.editing.acceptable(self.class_name)
        if isinstance(proposal, Refused):
            self.message.emit(proposal.reason)
        else:
            self.undo_stack.push(AddAnnotationCommand(self, self.class_name, proposal))

    # ----- prompts and proposal -----------------------------------------------

    def add_point(self, x: float, y: float, positive: bool) -> None:
        self._push(self.editing.click(x, y, positive))

    def set_box(self, x0: float, y0: float, x1: float, y1: float) -> None:
        self._push(self.editing.box(x0, y0, x1, y1))

    def next_choice(self) -> None:
        """Propose the segmenter's next mask for the same prompts, from what the current one was refined from."""
        self._push(self.editing.next_choice())

    def clear_prompts(self) -> None:
        self._push(self.editing.clear())

    def stroke(self, points: list[tuple[float, float]], erase: bool) -> None:
        """A brush (or eraser) stroke: edits the selected annotation, else the pending proposal."""
        self._push(self.editing.stroke(points, self.radius, erase))

    def _push(self, edit: PromptEdit | MaskEdit | Refused | None) -> None:
        """Push a gesture's edit on the undo stack, or say why it does not apply."""
        if isinstance(edit, Refused):
            self.message.emit(edit.reason)
        elif isinstance(edit, MaskEdit):
            self.undo_stack.push(UpdateAnnotationCommand(self, edit.annotation, edit.mask, edit.text))
        elif edit is not None:
            self.undo_stack.push(PromptCommand(self, edit))

    def set_prompt_state(self, state: PromptState, recompute: bool = False) -> None:
        """Show ``state``; with ``recompute`` a new proposal is computed (``state.proposal``, else the one it
        refines from, is shown meanwhile)."""
        request = self.editing.show(state, recompute)
        if request is not None:
            self._request_proposal(request)
        self.proposalChanged.emit()

    def proposal_outline(self) -> list[np.ndarray]:
        return self.editing.proposal_outline()

    def inside(self, x: float, y: float) -> bool:
        """Whether image pixel (x, y) lies on the current frame."""
        return self.editing.inside(x, y)

    def _request_proposal(self, request: ProposalRequest | None) -> None:
        if request is None:
            return
        if self.cache is None or self.frame is None:
            if self.segmenter is None:
                self.message.emit("The segmenter is still loading; the proposal follows")
            return
        frame, cache, segmenter, run_name = self.frame, self.cache, self.segmenter, self.run.name

        def job(_progress):
            return segmenter.propose(cache.get(run_name, frame), request.prompts, request.previous)

        task = Task(job, "proposal")
        task.signals.finished.connect(lambda result: self.embedder.embedded(run_name, frame.index))
        task.signals.finished.connect(lambda result: self._proposal_done(request, result))
        task.signals.failed.connect(self._background_failed)
        self.proposer.clear_queued()
        self.proposer.start(task)

    def _proposal_done(self, request: ProposalRequest, proposal: Proposal) -> None:
        if not self.stopped and self.editing.arrived(request, proposal):
            self.proposalChanged.emit()

    def _prefetch(self) -> None:
        """Embed the run in the background from the current frame on."""
        if self.cache is not None and self.index in self.order:
            self.embedder.follow(self.index, self.frames.get)

    def _background_failed(self, exc: BaseException) -> None:
        """Report each distinct background error once (prefetching would repeat it for every frame)."""
        text = f"{type(exc).__name__}: {exc}"
        if not self.stopped and not isinstance(exc, Cancelled) and text not in self._reported:
            self._reported.add(text)
            self.error.emit(exc)

    # ----- propagation and other long work ----------------------------------

    def propagate(self) -> None:
        """Propagate this frame's masks to the next labeling frame of the run, then show that frame."""
        propagation_job.propagate_next(self)

    def run_job(self, function: Callable, text: str, on_done: Callable) -> Task:
        """Run long work (import, demo, propagation) in the background with progress in the status bar."""
        task = Task(function, text)
        task.signals.progress.connect(lambda done, total, _t: self.busy.emit(text, done, max(total, 1)))
        task.signals.finished.connect(lambda result: self._job_ended(text, on_done, result))
        task.signals.failed.connect(lambda exc: self._job_ended(text, self.error.emit, exc))
        self.busy.emit(text, 0, -1)
        return self.jobs.start(task)

    def _job_ended(self, text: str, then: Callable, outcome) -> None:
        """A background job ``text`` finished or failed: clear its progress, then hand ``outcome`` to ``then``
        (nothing once the window has closed)."""
        if self.stopped:
            return
        self.busy.emit(text, 0, 0)
        then(outcome)

    def cancel_background(self) -> None:
        """Cancel all background work and wait for it (used before switching project)."""
        for runner in (self.jobs, self.proposer, self.frames):
            runner.shutdown()
        self.embedder.stop()

    def shut_down(self) -> None:
        """Stop for good (the window closes): cancel and wait for background work, ignore late results, close."""
        self.stopped = True
        self.cancel_background()
        if self.project is not None:
            self.project.close()
            self.project = None
