"""The Label tab's state without Qt: gestures as undoable edits, Tab through the choices, accept, clear, stepping,
and the stale-proposal rule (a segmenter answer for older prompts is dropped)."""

from __future__ import annotations

import numpy as np
import pytest

from labeling.editor_state import EditorState, MaskEdit, PromptEdit, PromptState, Refused
from labeling.frame_annotations import drawing_order
from labeling.segmenters.builtin import BuiltinSegmenter
from labeling.segmenters.base import Prompts
from tests.support.demo_subset import demo_subset_project

SHAPE = (240, 320)  # the small demo frames


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    """Three demo frames, the first and last labeled: each frame's annotations in drawing order, and the frame."""
    project, _ = demo_subset_project(tmp_path_factory.mktemp("state") / "project", [0, 8, 16], labeled=(0, 2))
    run = project.run("demo")
    loaded = [(drawing_order(project, "demo", i), run.load(i)) for i in range(3)]
    project.close()
    assert loaded[0][1].color.shape[:2] == SHAPE and loaded[0][0] and not loaded[1][0]
    return loaded


@pytest.fixture(scope="module")
def segmenter():
    return BuiltinSegmenter()


def answer(segmenter, frame, request):
    """What the segmenter proposes for ``request`` on ``frame`` (as the window's worker computes it)."""
    return segmenter.propose(segmenter.embed(frame), request.prompts, request.previous)


def shown(frames, index: int = 0) -> EditorState:
    state = EditorState()
    state.step_to_frame(SHAPE, frames[index][0])
    return state


def test_a_click_recomputes_and_its_answer_is_shown(frames, segmenter):
    state = shown(frames)
    silage = next(m for a, m in zip(state.annotations, state.masks) if a.class_name == "silage")
    y, x = np.argwhere(silage)[len(np.argwhere(silage)) // 2]
    edit = state.click(float(x), float(y), positive=True)
    assert isinstance(edit, PromptEdit) and edit.recompute and edit.text == "Add positive point"
    assert edit.after.prompts.positive == ((float(x), float(y)),) and state.prompts.is_empty()  # not yet applied
    request = state.show(edit.after, edit.recompute)
    assert request.prompts == edit.after.prompts and request.previous is None
    proposal = answer(segmenter, frames[0][1], request)
    assert state.arrived(request, proposal) and state.proposal is proposal
    assert proposal.mask[y, x]
    assert state.click(-1, 5, positive=True) is None  # off the frame: no prompt


def test_an_answer_for_older_prompts_is_dropped(frames, segmenter):
    state = shown(frames)
    first = state.show(state.click(20, 40, positive=True).after, recompute=True)
    second = state.show(state.click(30, 10, positive=False).after, recompute=True)
    late = answer(segmenter, frames[0][1], first)
    assert not state.arrived(first, late) and state.proposal is None  # the first click's answer came too late
    current = answer(segmenter, frames[0][1], second)
    assert state.arrived(second, current) and state.proposal is current
    state.step_to_frame(SHAPE, frames[1][0])
    assert not state.arrived(second, current) and state.proposal is None  # nor one for the frame left behind


def test_tab_walks_the_choices_from_what_the_proposal_refined_from(frames, segmenter):
    state = shown(frames)
    assert state.next_choice() == Refused("The segmenter offers no other mask for these prompts")
    ys, xs = np.nonzero(state.masks[0])
    box = state.box(xs.min() - 2.0, ys.min() - 2.0, xs.max() + 3.0, ys.max() + 3.0)
    assert box.text == "Draw box" and box.after.prompts.box[2:] == (min(xs.max() + 3.0, 320), min(ys.max() + 3.0, 240))
    request = state.show(box.after, box.recompute)
    first = answer(segmenter, frames[0][1], request)
    state.arrived(request, first)
    assert first.choices > 1
    tab = state.next_choice()
    assert tab.text == f"Mask choice 2 of {first.choices}" and tab.after.prompts.choice == 1
    assert tab.after.proposal is first and tab.after.refined_from is None
    before = state.prompt_state()
    request = state.show(tab.after, tab.recompute)
    assert state.proposal is first and request.previous is None  # the first mask shows until the second arrives
    assert state.next_choice() == Refused("The proposal is still being computed")
    state.arrived(request, answer(segmenter, frames[0][1], request))
    assert state.proposal.choice == 1 and not np.array_equal(state.proposal.mask, first.mask)
    state.show(before)  # undo
    assert state.prompts.choice == 0 and state.proposal is first
    assert state.box(10, 10, 11, 40) is None  # a slip of the mouse is no box


def test_accept_needs_a_mask_and_a_class_and_clear_drops_everything(frames):
    state = shown(frames)
    assert state.acceptable("cow") == Refused("No proposal to accept: click on the object first")
    assert state.clear() is None
    stroke = state.stroke([(30.0, 20.0)], 4, erase=False)
    assert stroke.text == "Brush proposal" and not stroke.recompute
    assert state.show(stroke.after, stroke.recompute) is None
    assert state.proposal.mask[20, 30] and state.acceptable(None) == Refused("No class to accept into")
    assert state.acceptable("cow") is state.proposal
    erased = state.stroke([(30.0, 20.0)], 6, erase=True)
    assert erased.text == "Erase proposal" and not erased.after.proposal.mask.any()
    clear = state.clear()
    assert clear.after == PromptState() and not clear.recompute
    state.show(clear.after)
    assert state.prompts == Prompts() and state.proposal is None


def test_stepping_shows_the_frames_annotations_and_forgets_prompts_and_selection(frames):
    state = shown(frames)
    assert [a.frame_index for a in state.annotations] == [0] * len(frames[0][0])
    assert all(np.array_equal(m, a.mask()) for a, m in zip(state.annotations, state.masks))
    assert state.select_next() and state.selected_id == state.annotations[-1].id  # topmost first
    assert state.hover(state.annotations[0]) and not state.hover(state.annotations[0])
    state.show(state.click(5, 5, positive=True).after, recompute=True)
    overlay = state.overlay({"silage": "#3cb44b", "cow": "#e6194b"}, 0.5, set())
    assert overlay.shape == (*SHAPE, 4) and overlay[..., 3].any()
    state.step_to_frame(SHAPE, frames[2][0])
    assert state.prompts.is_empty() and state.selected_id is None and state.hovered_id is None
    assert [a.frame_index for a in state.annotations] == [2] * len(frames[2][0])
    state.step_to_frame(None, [])  # an unreadable frame: nothing to click on or draw
    assert state.click(5, 5, positive=True) is None and state.overlay({}, 0.5, set()) is None
    assert not state.select_next()


def test_a_stroke_edits_the_selected_annotation_not_the_proposal(frames):
    state = shown(frames)
    state.select_next()
    top = state.selected()
    ys, xs = np.nonzero(top.mask())
    inside = (float(xs[len(xs) // 2]), float(ys[len(ys) // 2]))
    erased = state.stroke([inside], 5, erase=True)
    assert isinstance(erased, MaskEdit) and erased.annotation is top and erased.text == f"Erase {top.class_name}"
    assert not erased.mask[int(inside[1]), int(inside[0])] and erased.mask.sum() < top.mask().sum()
    assert state.proposal is None  # the pending proposal is untouched
    state.select(None)
    assert isinstance(state.stroke([inside], 5, erase=False), PromptEdit)
