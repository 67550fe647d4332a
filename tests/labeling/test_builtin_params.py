"""BuiltinParams: the built-in segmenter's tunables, the embedding cache key derived from them, and --set parsing."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from labeling.errors import BarnlabError
from labeling.run import Frame, read_color, read_depth
from labeling.segmenters.base import Prompts
from labeling.segmenters.builtin import BuiltinParams, BuiltinSegmenter
from labeling.segmenters.builtin.params import EMBED_FIELDS


def test_the_cache_key_follows_the_parameters_embed_uses():
    key = BuiltinSegmenter().cache_key
    assert key.startswith("builtin-") and key == BuiltinSegmenter(BuiltinParams()).cache_key
    for name in EMBED_FIELDS:
        default = getattr(BuiltinParams(), name)
        changed = default[:-1] if isinstance(default, tuple) else default * 2
        assert BuiltinSegmenter(dataclasses.replace(BuiltinParams(), **{name: changed})).cache_key != key, name
    for name in ("grow", "iterations", "logit"):  # what only ``propose`` uses keeps the cached embeddings
        assert BuiltinSegmenter(dataclasses.replace(BuiltinParams(), **{name: 9})).cache_key == key, name


def test_settings_are_parsed_with_the_fields_types():
    params = BuiltinParams().with_settings(["grow=2", "iterations=5", "rail_reach=(3, 6)"])
    assert params.grow == 2.0 and isinstance(params.grow, float)
    assert params.iterations == 5 and params.rail_reach == (3, 6)
    assert params.far == BuiltinParams().far  # the rest stays
    with pytest.raises(BarnlabError, match="no parameter 'grwo'"):
        BuiltinParams().with_settings(["grwo=2"])
    with pytest.raises(BarnlabError, match="iterations takes int values"):
        BuiltinParams().with_settings(["iterations=2.5"])
    with pytest.raises(BarnlabError, match="not a number"):
        BuiltinParams().with_settings(["grow=fast"])


def test_a_parameter_changes_the_proposal(fr3_walking):
    """The parameters reach the stages: fewer GrabCut rounds and a wider click disk give another mask."""
    frame = Frame(0, 0.0, read_color(next((fr3_walking / "rgb").glob("*.png"))),
                  read_depth(next((fr3_walking / "depth").glob("*.png"))))
    prompts = Prompts(positive=((320.0, 240.0),))
    default = BuiltinSegmenter()
    tuned = BuiltinSegmenter(BuiltinParams(iterations=1, click_radius=0.05))
    first = default.propose(default.embed(frame), prompts).mask
    again = default.propose(default.embed(frame), prompts).mask
    other = tuned.propose(tuned.embed(frame), prompts).mask
    assert np.array_equal(first, again) and not np.array_equal(first, other)
