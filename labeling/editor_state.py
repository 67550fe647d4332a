"""The Label tab's state without Qt: the current frame's annotations and selection, the prompts, the proposal
and its mask choice, and which segmenter answer is still wanted.

Each gesture returns what it leads to (a :class:`PromptEdit` or :class:`MaskEdit` to push on the undo stack,
a :class:`Refused` with the reason to show, or None for nothing), so the window's adapter only pushes,
repaints and signals.
Every prompt change bumps a generation number; a proposal computed for an older generation is dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from labeling import mask_edit, overlay, prompting
from labeling.frame_annotations import next_in_turn
from labeling.project import Annotation
from labeling.segmenters.base import Prompts, Proposal


@dataclass(frozen=True)
class PromptState:
    """What undo restores: the prompts, the proposal shown and the proposal it was refined from."""

    prompts: Prompts = Prompts()
    proposal: Proposal | None = None
    refined_from: Proposal | None = None


@dataclass(frozen=True)
class PromptEdit:
    """One undoable prompt change: its undo text, the state it leads to, and whether the segmenter recomputes
    (``after.proposal`` is shown meanwhile, else ``after.refined_from``)."""

    text: str
    after: PromptState
    recompute: bool


@dataclass(frozen=True)
class MaskEdit:
    """A brush or eraser stroke on an accepted annotation: its undo text and the annotation's new mask."""

    text: str
    annotation: Annotation
    mask: np.ndarray


@dataclass(frozen=True)
class Refused:
    """A gesture that does not apply now, with the sentence the status bar shows."""

    reason: str


@dataclass(frozen=True)
class ProposalRequest:
    """A proposal the segmenter is to compute for ``prompts``, refined from ``previous``; its answer counts only
    while ``generation`` is current."""

    generation: int
    prompts: Prompts
    previous: Proposal | None


class EditorState:
    """The labeling state of one frame at a time; ``shape`` (h, w) is None while no frame is shown."""

    def __init__(self):
        self.shape: tuple[int, int] | None = None
        self.annotations: list[Annotation] = []  # of the current frame, drawn in this order
        self.masks: list[np.ndarray] = []
        self.selected_id: int | None = None
        self.hovered_id: int | None = None  # the annotation under the cursor
        self.prompts = Prompts()
        self.proposal: Proposal | None = None
        self.refined_from: Proposal | None = None  # the proposal the current one was computed from
        self.generation = 0  # bumped by every prompt change: proposals computed for older prompts are dropped
        self.answered = 0  # the generation whose proposal is shown (another one is still being computed)

    # ----- frame and annotations -----------------------------------------------

    def step_to_frame(self, shape: tuple[int, int] | None, annotations: list[Annotation]) -> None:
        """Show another frame (``shape`` None: unreadable) with its ``annotations``: prompts and selection go."""
        self.shape = shape
        self.prompts, self.proposal, self.refined_from = Prompts(), None, None
        self.hovered_id = None
        self.generation += 1
        self.set_annotations(annotations)

    def set_annotations(self, annotations: list[Annotation], select: int | None = None) -> None:
        """The current frame's annotations in drawing order, now with ``select`` selected."""
        self.annotations, self.masks = annotations, [a.mask() for a in annotations]
        self.selected_id = select

    def selected(self) -> Annotation | None:
        return next((a for a in self.annotations if a.id == self.selected_id), None)

    def select(self, annotation_id: int | None) -> None:
        self.selected_id = annotation_id

    def select_next(self) -> bool:
        """Select the frame's masks in turn, topmost first; False when the frame has none."""
        if not self.annotations:
            return False
        self.selected_id = next_in_turn(self.annotations, self.selected_id)
        return True

    def hover(self, annotation: Annotation | None) -> bool:
        """Note the annotation under the cursor; whether that changed what is hovered."""
        hovered = None if annotation is None else annotation.id
        changed, self.hovered_id = hovered != self.hovered_id, hovered
        return changed

    def annotation_at(self, x: float, y: float, hidden: set[str]) -> Annotation | None:
        return overlay.visible_annotation_at(self.annotations, self.masks, x, y, hidden)

    def overlay(self, colors: dict[str, str], opacity: float, hidden: set[str]) -> np.ndarray | None:
        """RGBA image of the visible annotations, the selected one highlighted; None without a frame."""
        if self.shape is None:
            return None
        return overlay.annotations_overlay(self.shape, self.annotations, self.masks, colors, opacity, hidden,
                                           self.selected_id)

    def hover_overlay(self, colors: dict[str, str], hidden: set[str]) -> np.ndarray | None:
        """RGBA image with the bright outline of the annotation under the cursor, or None."""
        return overlay.hovered_outline(self.annotations, self.masks, colors, hidden, self.hovered_id)

    # ----- gestures --------------------------------------------------------------

    def inside(self, x: float, y: float) -> bool:
        """Whether image pixel (x, y) lies on the current frame."""
        return self.shape is not None and prompting.inside(self.shape, x, y)

    def click(self, x: float, y: float, positive: bool) -> PromptEdit | None:
        """A positive or negative click, refined from the mask shown (whichever choice)."""
        if not self.inside(x, y):
            return None
        prompts = prompting.with_point(self.prompts, x, y, positive)
        return PromptEdit("Add positive point" if positive else "Add negative point",
                          PromptState(prompts, None, self.proposal), recompute=True)

    def box(self, x0: float, y0: float, x1: float, y1: float) -> PromptEdit | None:
        """A box prompt (clipped to the frame); None for none or a slip of the mouse."""
        if self.shape is None:
            return None
        prompts = prompting.with_box(self.prompts, x0, y0, x1, y1, self.shape)
        if prompts is None:
            return None
        return PromptEdit("Draw box", PromptState(prompts, None, self.proposal), recompute=True)

    def next_choice(self) -> PromptEdit | Refused:
        """The segmenter's next mask for the same prompts, from what the current one was refined from."""
        proposal = self.proposal
        if proposal is None or proposal.choices < 2:
            return Refused("The segmenter offers no other mask for these prompts")
        if self.answered != self.generation:
            return Refused("The proposal is still being computed")
        prompts = prompting.next_choice(self.prompts, proposal)
        return PromptEdit(f"Mask choice {prompts.choice + 1} of {proposal.choices}",
                          PromptState(prompts, proposal, self.refined_from), recompute=True)

    def clear(self) -> PromptEdit | None:
        """Drop the prompts and the proposal (None when there is nothing to drop)."""
        if self.prompts.is_empty() and self.proposal is None:
            return None
        return PromptEdit("Clear prompts", PromptState(), recompute=False)

    def stroke(self, points: list[tuple[float, float]], radius: int, erase: bool) -> MaskEdit | PromptEdit | None:
        """A brush or eraser stroke: on the selected annotation, else on the pending proposal (a new one when
        there is none)."""
        if self.shape is None:
            return None
        name, selected = "Erase" if erase else "Brush", self.selected()
        if selected is not None:
            return MaskEdit(f"{name} {selected.class_name}", selected,
                            mask_edit.stroke(selected.mask(), points, radius, not erase))
        proposal = prompting.stroked(self.proposal, self.shape, points, radius, erase)
        return PromptEdit(f"{name} proposal", PromptState(self.prompts, proposal, self.refined_from), recompute=False)

    def acceptable(self, class_name: str | None) -> Proposal | Refused:
        """The proposal to store into ``class_name``, or why there is none to accept."""
        if self.proposal is None or not self.proposal.mask.any():
            return Refused("No proposal to accept: click on the object first")
        if class_name is None:
            return Refused("No class to accept into")
        return self.proposal

    # ----- prompt state and the segmenter's answers -------------------------------

    def prompt_state(self) -> PromptState:
        return PromptState(self.prompts, self.proposal, self.refined_from)

    def show(self, state: PromptState, recompute: bool = False) -> ProposalRequest | None:
        """Show ``state`` (a new generation); with ``recompute`` and prompts, the request for the new proposal."""
        self.prompts, self.refined_from = state.prompts, state.refined_from
        self.generation += 1
        if recompute and not state.prompts.is_empty():
            self.proposal = state.proposal if state.proposal is not None else state.refined_from
            return self.request(state.refined_from)
        self.proposal, self.answered = state.proposal, self.generation
        return None

    def request(self, previous: Proposal | None) -> ProposalRequest | None:
        """A proposal for the current prompts refined from ``previous``; None when there are no prompts."""
        return None if self.prompts.is_empty() else ProposalRequest(self.generation, self.prompts, previous)

    def arrived(self, request: ProposalRequest, proposal: Proposal) -> bool:
        """The segmenter answered ``request``: shown (True) unless the prompts changed since (dropped, False)."""
        if request.generation != self.generation:
            return False
        self.proposal, self.answered = proposal, request.generation
        return True

    def proposal_outline(self) -> list[np.ndarray]:
        return [] if self.proposal is None else overlay.mask_outline(self.proposal.mask)
