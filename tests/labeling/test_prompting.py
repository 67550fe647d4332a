"""The Label tab's gestures as Qt-free functions: clicks, boxes, Tab, brush strokes, stepping, selection order."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from labeling import prompting
from labeling.frame_annotations import next_in_turn
from labeling.frame_state import stepped
from labeling.segmenters.base import Prompts, Proposal


def test_a_click_adds_a_rounded_point_and_starts_from_the_first_choice() -> None:
    prompts = prompting.with_point(Prompts(choice=2), 10.04, 20.06, positive=True)
    assert prompts.positive == ((10.0, 20.1),) and prompts.choice == 0
    prompts = prompting.with_point(prompts, 5, 6, positive=False)
    assert prompts.negative == ((5, 6),) and prompts.positive == ((10.0, 20.1),)


def test_a_box_is_clipped_to_the_frame_and_a_tiny_one_is_no_prompt() -> None:
    prompts = prompting.with_box(Prompts(), -5, 10, 700, 30.04, (480, 640))
    assert prompts.box == (0.0, 10.0, 640.0, 30.0)
    assert prompting.with_box(Prompts(), 10, 10, 11.5, 40, (480, 640)) is None


def test_tab_asks_for_the_next_choice_wrapping_round() -> None:
    proposal = Proposal(np.zeros((4, 4), bool), 0.9, choice=2, choices=3)
    assert prompting.next_choice(Prompts(box=(0, 0, 2, 2)), proposal).choice == 0


def test_a_stroke_paints_into_the_proposal_or_a_new_one() -> None:
    made = prompting.stroked(None, (20, 20), [(10.0, 10.0)], 3, erase=False)
    assert made.mask[10, 10] and not made.mask[0, 0] and made.score == 1.0
    erased = prompting.stroked(made, (20, 20), [(10.0, 10.0)], 3, erase=True)
    assert not erased.mask.any()
    assert prompting.inside((20, 30), 29.5, 0) and not prompting.inside((20, 30), 30, 0)


def test_stepping_is_held_at_the_ends_and_selection_goes_topmost_first() -> None:
    order = [0, 3, 6, 9]
    assert (stepped(order, 3, 1), stepped(order, 9, 1), stepped(order, 0, -1), stepped(order, 5, 2)) == (6, 9, 0, 6)
    annotations = [SimpleNamespace(id=i) for i in (4, 7, 9)]  # drawn in this order: 9 is on top
    assert [next_in_turn(annotations, s) for s in (None, 9, 7, 4)] == [9, 7, 4, 9]
    assert next_in_turn([], None) is None
