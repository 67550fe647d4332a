"""SAM ONNX pre/post-processing, checked through real onnxruntime sessions on ONNX test doubles."""

import os

import numpy as np
import pytest

import tests.support.doubles.sam_onnx as doubles
from labeling.errors import BarnlabError, InputError
from labeling.run import Frame
from labeling.segmenters import catalog
from labeling.segmenters.base import Prompts
from labeling.segmenters.cache import EmbeddingCache
from labeling.segmenters.model_hash import file_sha256, sidecar
from labeling.segmenters.sam_contract import IMAGENET_MEAN, IMAGENET_STD, SAM1_MEAN, SAM1_STD, pads_points_inside
from labeling.segmenters.sam_transforms import encoder_input, resized_size

CONTRACTS = ("sam1-preprocess", "sam1", "sam2")
SIZES = ((480, 640), (300, 200), (97, 333))


class FeedSpy:
    """Wraps an onnxruntime session and records each feed it runs."""

    def __init__(self, session):
        self.session, self.feeds = session, []

    def __getattr__(self, name):
        return getattr(self.session, name)

    def run(self, names, feed):
        self.feeds.append(feed)
        return self.session.run(names, feed)


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    folder = tmp_path_factory.mktemp("models")
    for contract in CONTRACTS:
        doubles.write_pair(folder, f"double-{contract}", contract)
    return folder


def _segmenter(models, contract):
    return catalog.load_segmenter(f"double-{contract}", models)


def _frame(h, w, value=(200, 100, 50)):
    return Frame(0, 0.0, np.broadcast_to(np.array(value, np.uint8), (h, w, 3)).copy(), None)


def test_contracts_are_detected_and_listed(models, tmp_path):
    specs = {s.name: s for s in catalog.find_models(models)}
    assert {n: s.contract for n, s in specs.items()} == {f"double-{c}": c for c in CONTRACTS}
    (models / "lonely.encoder.onnx").write_bytes((models / "double-sam1.encoder.onnx").read_bytes())
    try:
        lonely = {s.name: s for s in catalog.find_models(models)}["lonely"]
        assert lonely.contract is None and "lonely.decoder.onnx is missing" in lonely.problem
        assert catalog.model_names(models) == sorted(f"double-{c}" for c in CONTRACTS)  # the menu's: pairs only
    finally:
        (models / "lonely.encoder.onnx").unlink()
    segmenter = _segmenter(models, "sam2")
    assert segmenter.provider in ("CPU", "CUDA") and catalog.load_segmenter("builtin").provider == "CPU"
    assert segmenter.describe() == (f"SAM model double-sam2 (sam2): {models / 'double-sam2.encoder.onnx'}, "
                                    f"double-sam2.decoder.onnx")


def test_a_mask_fed_back_follows_each_backends_low_res_frame(models):
    mask = np.zeros((60, 120), bool)
    mask[:, :60] = True
    builtin = catalog.load_segmenter("builtin").as_previous(mask)
    assert builtin.low_res_logits.shape == (60, 120) and (builtin.low_res_logits > 0).sum() == mask.sum()
    sam1 = _segmenter(models, "sam1").as_previous(mask).low_res_logits  # the long side scaled to 256, padded
    assert sam1.shape == (256, 256)
    assert (sam1[:128, :128] > 0).all() and (sam1[:, 128:] < 0).all() and (sam1[128:] < 0).all()
    sam2 = _segmenter(models, "sam2").as_previous(mask).low_res_logits  # the whole image stretched
    assert (sam2[:, :128] > 0).all() and (sam2[:, 128:] < 0).all()


def test_unknown_contract_lists_the_inputs_found(tmp_path):
    doubles.sam1_encoder(tmp_path / "odd.encoder.onnx", preprocess=False)
    doubles.sam2_encoder(tmp_path / "odd.decoder.onnx")  # an encoder where the decoder should be
    with pytest.raises(InputError) as error:
        catalog.load_segmenter("odd", tmp_path)
    assert "unknown SAM export contract" in str(error.value) and "image [1, 3, 1024, 1024]" in str(error.value)
    assert "odd" in catalog.find_models(tmp_path)[0].name and catalog.find_models(tmp_path)[0].problem
    with pytest.raises(BarnlabError, match="available: builtin"):
        catalog.load_segmenter("absent", tmp_path)
    with pytest.raises(BarnlabError) as error:  # the app without a models folder
        catalog.load_segmenter("absent")
    assert str(error.value) == ("no segmenter named 'absent' (no models folder: choose one or set BARNLAB_MODELS); "
                                "available: builtin") and error.value.setting == "models folder"


@pytest.mark.parametrize("contract", CONTRACTS)
@pytest.mark.parametrize("size", SIZES)
def test_a_click_gives_a_mask_at_the_click_in_original_pixels(models, contract, size):
    h, w = size
    segmenter = _segmenter(models, contract)
    embedding = segmenter.embed(_frame(h, w))
    for x, y in ((0.3 * w, 0.6 * h), (0.8 * w, 0.2 * h)):
        proposal = segmenter.propose(embedding, Prompts(positive=((x, y),)))
        assert proposal.mask.shape == (h, w)
        ys, xs = np.nonzero(proposal.mask)
        assert proposal.mask[int(y), int(x)]
        # the disk has radius RADIUS in SAM's 1024 frame: its extent in original pixels follows the scaling
        if contract == "sam2":
            rx, ry = doubles.RADIUS * w / 1024, doubles.RADIUS * h / 1024
        else:
            rx = ry = doubles.RADIUS * max(h, w) / 1024
        assert abs(xs.mean() - x) < 1.5 and abs(ys.mean() - y) < 1.5
        assert abs((xs.max() - xs.min()) / 2 - rx) < 1.5 + 0.2 * rx
        assert abs((ys.max() - ys.min()) / 2 - ry) < 1.5 + 0.2 * ry
        if contract == "sam2":
            assert proposal.score == pytest.approx(max(doubles.SAM2_IOU))


def test_choices_walk_the_decoders_masks_by_predicted_iou(models):
    segmenter = _segmenter(models, "sam2")
    embedding = segmenter.embed(_frame(240, 320))
    click = Prompts(positive=((100.0, 120.0),))
    by_choice = [segmenter.propose(embedding, Prompts(click.positive, choice=k)) for k in range(4)]
    assert [p.choices for p in by_choice] == [3, 3, 3, 3]
    assert [p.choice for p in by_choice] == [0, 1, 2, 0]
    assert [p.score for p in by_choice] == pytest.approx(sorted(doubles.SAM2_IOU, reverse=True) + [0.8])
    assert by_choice[0].mask[120, 100] and not by_choice[1].mask.any() and not by_choice[2].mask.any()
    assert np.array_equal(by_choice[3].mask, by_choice[0].mask)  # past the last choice it starts over


def test_sam1_offers_the_multimask_outputs_and_a_single_mask_export_its_one_mask(models, tmp_path):
    click = Prompts(positive=((100.0, 120.0),))
    sam1 = _segmenter(models, "sam1")
    embedding = sam1.embed(_frame(240, 320))
    by_choice = [sam1.propose(embedding, Prompts(click.positive, choice=k)) for k in range(3)]
    # mask 0, the single-mask answer, is never offered although the decoder predicts it best
    assert [p.choices for p in by_choice] == [3, 3, 3]
    assert [p.score for p in by_choice] == pytest.approx(sorted(doubles.SAM1_IOU[1:], reverse=True))
    assert by_choice[0].mask[120, 100] and not by_choice[0].mask.all()
    doubles.write_pair(tmp_path, "single", "sam1", single_mask=True)
    single = catalog.load_segmenter("single", tmp_path)
    proposal = single.propose(single.embed(_frame(240, 320)), click)
    assert proposal.choices == 1 and proposal.score == pytest.approx(0.9) and proposal.mask[120, 100]


@pytest.mark.parametrize("contract", CONTRACTS)
def test_box_corners_labels_and_mask_input_are_fed_as_specified(models, contract):
    h, w = 300, 200
    segmenter = _segmenter(models, contract)
    spy = segmenter._decoder = FeedSpy(segmenter._decoder)
    embedding = segmenter.embed(_frame(h, w))
    box = (20.0, 100.0, 120.0, 180.0)
    proposal = segmenter.propose(embedding, Prompts(negative=((10.0, 10.0),), box=box))
    feed = spy.feeds[-1]
    if contract == "sam2":
        sx, sy = 1024 / w, 1024 / h
    else:  # ResizeLongestSide scales by the rounded resized size
        sy, sx = np.array(resized_size(h, w)) / (h, w)
    assert feed["point_labels"].tolist() == [[0.0, 2.0, 3.0]]
    assert np.allclose(feed["point_coords"][0], [[10 * sx, 10 * sy], [20 * sx, 100 * sy], [120 * sx, 180 * sy]])
    assert feed["has_mask_input"].tolist() == [0.0] and not feed["mask_input"].any()
    assert feed["mask_input"].shape == (1, 1, 256, 256)
    assert proposal.mask[140, 70] and not proposal.mask[10, 10]  # the double's disk sits at the box centre
    if contract != "sam2":
        assert feed["orig_im_size"].tolist() == [h, w]

    segmenter.propose(embedding, Prompts(positive=((50.0, 60.0),)), previous=proposal)
    feed = spy.feeds[-1]
    assert feed["has_mask_input"].tolist() == [1.0]
    assert np.array_equal(feed["mask_input"][0, 0], proposal.low_res_logits)


def test_the_padding_point_is_added_only_where_the_graph_does_not_add_it(models, tmp_path):
    doubles.write_pair(tmp_path, "sam2-unpadded", "sam2", pads_inside=False)
    inside = _segmenter(models, "sam2")
    outside = catalog.load_segmenter("sam2-unpadded", tmp_path)
    sam1 = _segmenter(models, "sam1")
    assert (inside.pads_inside, outside.pads_inside, sam1.pads_inside) == (True, False, False)
    assert pads_points_inside(inside.decoder_path) and not pads_points_inside(sam1.decoder_path)
    click, box = Prompts(positive=((50.0, 60.0),)), Prompts(box=(20.0, 100.0, 120.0, 180.0))
    fed = {}
    for name, segmenter in (("inside", inside), ("outside", outside), ("sam1", sam1)):
        spy = segmenter._decoder = FeedSpy(segmenter._decoder)
        embedding = segmenter.embed(_frame(300, 200))
        for prompts in (click, box):
            segmenter.propose(embedding, prompts)
        fed[name] = [feed["point_labels"].tolist() for feed in spy.feeds]
        assert spy.feeds[0]["point_coords"].shape[1] == len(fed[name][0][0])
    assert fed["inside"] == [[[1.0]], [[2.0, 3.0]]]  # samexporter's SAM 2 graph pads itself
    assert fed["outside"] == [[[1.0, -1.0]], [[2.0, 3.0, -1.0]]]  # SAM 2's prompt encoder always pads
    assert fed["sam1"] == [[[1.0, -1.0]], [[2.0, 3.0]]]  # SAM 1 pads only where there is no box


@pytest.mark.parametrize("size", ((480, 640), (720, 1280), (640, 360), (300, 200)))
def test_full_size_masks_come_from_the_low_res_logits_not_the_baked_crop(models, size):
    """On any frame but 3:2 the graph's own ``masks`` are cut to the export example's 683×1024 and misplaced."""
    h, w = size
    segmenter = _segmenter(models, "sam1")
    spy = segmenter._decoder = FeedSpy(segmenter._decoder)
    embedding = segmenter.embed(_frame(h, w))
    x, y = 0.7 * w, 0.8 * h  # low in the frame, where the baked crop loses or shifts content
    proposal = segmenter.propose(embedding, Prompts(positive=((x, y),)))
    ys, xs = np.nonzero(proposal.mask)
    radius = doubles.RADIUS * max(h, w) / 1024
    assert abs(xs.mean() - x) < 1.0 and abs(ys.mean() - y) < 1.0
    assert abs(proposal.mask.sum() - np.pi * radius ** 2) < 0.1 * np.pi * radius ** 2
    graph_masks = segmenter._decoder.session.run(["masks"], spy.feeds[-1])[0][0, 2] > 0
    assert graph_masks.shape == (h, w)
    if h / w != 683 / 1024:
        overlap = (graph_masks & proposal.mask).sum() / max((graph_masks | proposal.mask).sum(), 1)
        assert overlap < 0.8


def test_the_cache_key_follows_the_encoders_content_not_its_name_or_size(models, tmp_path):
    folder = tmp_path / "models"
    doubles.write_pair(folder, "m", "sam1")
    first = catalog.load_segmenter("m", folder)
    # another export of the same size: a same-length graph name makes different bytes
    doubles.sam1_encoder(tmp_path / "n.encoder.onnx", preprocess=False)
    other = tmp_path / "n.encoder.onnx"
    assert other.stat().st_size == first.encoder_path.stat().st_size
    assert other.read_bytes() != first.encoder_path.read_bytes()
    os.replace(other, first.encoder_path)
    second = catalog.load_segmenter("m", folder)
    assert second.cache_key != first.cache_key and first.contract in second.cache_key
    assert EmbeddingCache(tmp_path, second).folder != EmbeddingCache(tmp_path, first).folder
    # the digest is remembered beside the file, keyed by its size, time and inode
    fields = sidecar(first.encoder_path).read_text().split()
    assert fields[-1] == file_sha256(first.encoder_path) and fields[0] == str(first.encoder_path.stat().st_size)
    assert catalog.load_segmenter("m", folder).cache_key == second.cache_key


@pytest.mark.parametrize("size", SIZES)
def test_encoder_preprocessing_through_the_doubles(models, size):
    h, w = size
    rgb = np.array([200.0, 100.0, 50.0], np.float32)
    by_contract = {c: _segmenter(models, c).embed(_frame(h, w)).arrays for c in CONTRACTS}
    # inside-encoder preprocessing: raw 0-255 RGB, resized (the mean of a flat image is unchanged)
    assert np.allclose(by_contract["sam1-preprocess"]["image_embeddings"], rgb.mean(), rtol=1e-3)  # kept as float16
    # plain SAM 1: normalised, then zero-padded bottom/right: the pad adds zeros to the mean
    scale = 1024 / max(h, w)
    valid = int(h * scale + 0.5) * int(w * scale + 0.5) / 1024 ** 2
    expected = ((rgb - SAM1_MEAN) / SAM1_STD).mean() * valid
    assert np.allclose(by_contract["sam1"]["image_embeddings"], expected, rtol=1e-3)
    # SAM 2: stretched to 1024x1024, /255, ImageNet mean/std, no padding
    expected = ((rgb / 255 - IMAGENET_MEAN) / IMAGENET_STD).mean()
    for name in ("high_res_feats_0", "high_res_feats_1", "image_embed"):
        assert np.allclose(by_contract["sam2"][name], expected, rtol=1e-3)
    assert by_contract["sam2"]["high_res_feats_0"].shape == (1, 32, 256, 256)


@pytest.mark.parametrize("contract, mib", (("sam1", 2), ("sam2", 8)))  # float32: 4 and 16 MiB
def test_embeddings_are_cached_compactly_and_fed_to_the_decoder_as_float32(models, tmp_path, contract, mib):
    segmenter = _segmenter(models, contract)
    spy = segmenter._decoder = FeedSpy(segmenter._decoder)
    cache = EmbeddingCache(tmp_path, segmenter)
    cache.get("run", _frame(480, 640))
    stored = EmbeddingCache(tmp_path, segmenter).get("run", _frame(480, 640))  # read back from disk
    assert {v.dtype for v in stored.arrays.values()} == {np.dtype(np.float16)}
    assert mib * 2 ** 20 < cache.path("run", 0).stat().st_size < mib * 2 ** 20 + 4096
    proposal = segmenter.propose(stored, Prompts(positive=((320.0, 240.0),)))
    assert {spy.feeds[-1][k].dtype for k in stored.arrays} == {np.dtype(np.float32)} and proposal.mask[240, 320]


def test_plain_encoder_input_pads_with_zeros_after_normalising():
    tensor = encoder_input(np.full((300, 200, 3), 255, np.uint8), "sam1")
    assert tensor.shape == (1, 3, 1024, 1024)
    assert np.allclose(tensor[0, :, :, :683], ((255 - SAM1_MEAN) / SAM1_STD)[:, None, None])
    assert not tensor[0, :, :, 683:].any()
    assert encoder_input(np.zeros((300, 200, 3), np.uint8), "sam1-preprocess").shape == (1024, 683, 3)


def test_models_dir_precedence(monkeypatch, tmp_path):
    monkeypatch.setenv("BARNLAB_MODELS", str(tmp_path / "env"))
    assert catalog.models_dir("given", tmp_path / "default").name == "given"
    assert catalog.models_dir(None, tmp_path / "default") == tmp_path / "env"
    monkeypatch.delenv("BARNLAB_MODELS")
    assert catalog.models_dir(None, tmp_path / "default") == tmp_path / "default"
