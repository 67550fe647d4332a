"""The built-in segmenter on real Kinect data (TUM fr3 walking) against its Mask R-CNN person mask."""


import cv2
import numpy as np
import pytest

from labeling.run import Frame, read_color, read_depth
from labeling.segmenters.base import Prompts
from labeling.segmenters.builtin import BuiltinSegmenter


def iou(a, b):
    return np.count_nonzero(a & b) / max(1, np.count_nonzero(a | b))


@pytest.fixture
def fr3_frame(fr3_walking):
    color = read_color(next((fr3_walking / "rgb").glob("*.png")))
    depth = read_depth(next((fr3_walking / "depth").glob("*.png")))
    people = cv2.imread(str(next((fr3_walking / "mask").glob("*.png"))), cv2.IMREAD_UNCHANGED) == 0
    count, labels, stats, _ = cv2.connectedComponentsWithStats(people.astype(np.uint8))
    objects = [(labels == i, tuple(int(v) for v in (x, y, x + w, y + h)))
               for i, (x, y, w, h, _) in enumerate(stats) if i > 0]
    return Frame(0, 0.0, color, depth), objects


def test_one_box_per_person_on_real_kinect_data(fr3_frame):
    """The Mask R-CNN reference is dilated by about 12 px: our tight mask lies inside it, covers its core,
    and dilated like it scores well above the box itself."""
    frame, objects = fr3_frame
    segmenter = BuiltinSegmenter()
    embedding = segmenter.embed(frame)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (25, 25))
    scores, dilated_scores, box_scores = [], [], []
    for truth, box in objects:
        proposal = segmenter.propose(embedding, Prompts(box=box))
        mask = proposal.mask
        assert mask.shape == truth.shape and mask.dtype == bool
        assert np.count_nonzero(mask & truth) / np.count_nonzero(mask) > 0.9
        core = cv2.erode(truth.astype(np.uint8), kernel) > 0
        assert np.count_nonzero(mask & core) / np.count_nonzero(core) > 0.9
        box_mask = np.zeros_like(truth)
        box_mask[box[1]:box[3], box[0]:box[2]] = True
        scores.append(iou(mask, truth))
        dilated_scores.append(iou(cv2.dilate(mask.astype(np.uint8), kernel) > 0, truth))
        box_scores.append(iou(box_mask, truth))
    assert np.mean(scores) >= 0.74
    assert np.mean(dilated_scores) >= 0.83
    assert np.mean(dilated_scores) > np.mean(box_scores) + 0.1


def test_a_click_refines_and_previous_is_used(fr3_frame):
    frame, objects = fr3_frame
    truth, box = objects[0]
    segmenter = BuiltinSegmenter()
    embedding = segmenter.embed(frame)
    first = segmenter.propose(embedding, Prompts(box=box))
    assert first.low_res_logits is not None
    errors = first.mask & ~truth
    ys, xs = np.nonzero(cv2.distanceTransform(errors.astype(np.uint8), cv2.DIST_L2, 5) ==
                        cv2.distanceTransform(errors.astype(np.uint8), cv2.DIST_L2, 5).max())
    click = (float(xs[0]), float(ys[0]))
    second = segmenter.propose(embedding, Prompts(negative=(click,), box=box), previous=first)
    assert not second.mask[int(click[1]), int(click[0])]
    # the reference is dilated, so a tighter mask may score a lower IoU: check what the click should change
    precision = lambda mask: np.count_nonzero(mask & truth) / np.count_nonzero(mask)  # noqa: E731
    core = cv2.erode(truth.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (25, 25))) > 0
    assert precision(second.mask) >= precision(first.mask)
    assert np.count_nonzero(second.mask & core) / np.count_nonzero(core) > 0.7


def test_a_single_click_without_box_segments_the_clicked_object(fr3_frame):
    frame, objects = fr3_frame
    truth, _ = objects[0]
    ys, xs = np.nonzero(cv2.distanceTransform(truth.astype(np.uint8), cv2.DIST_L2, 5) > 30)
    click = (float(np.median(xs)), float(np.median(ys)))
    proposal = BuiltinSegmenter().propose(BuiltinSegmenter().embed(frame), Prompts(positive=(click,)))
    assert proposal.mask[int(click[1]), int(click[0])]
    assert iou(proposal.mask, truth) > 0.5


def test_works_without_depth_and_with_empty_prompts():
    rng = np.random.default_rng(0)
    color = rng.integers(0, 40, (120, 200, 3), dtype=np.uint8)
    color[30:90, 50:120] += 180
    segmenter = BuiltinSegmenter()
    embedding = segmenter.embed(Frame(0, 0.0, color, None))
    proposal = segmenter.propose(embedding, Prompts(box=(40, 20, 130, 100)))
    truth = np.zeros((120, 200), bool)
    truth[30:90, 50:120] = True
    assert iou(proposal.mask, truth) > 0.9
    assert proposal.choices == 1  # the second reading needs depth
    assert not segmenter.propose(embedding, Prompts()).mask.any()


def test_wide_unmeasured_areas_are_far_and_marked_while_specks_take_the_depth_beside_them():
    depth = np.full((120, 160), 2000, np.uint16)
    depth[:, 80:] = 3000
    depth[20:60, 20:60] = 0  # a wide hole (out of range)
    depth[90, 30] = depth[90, 120] = 0  # specks
    embedding = BuiltinSegmenter().embed(Frame(0, 0.0, np.zeros((120, 160, 3), np.uint8), depth))
    log_depth, unmeasured = embedding.arrays["log_depth"], embedding.arrays["unmeasured"]
    assert unmeasured[25:55, 25:55].all() and np.count_nonzero(unmeasured) < 45 * 45
    assert log_depth[40, 40] > np.log(3000) and np.exp(log_depth[90, [30, 120]]) == pytest.approx([2000, 3000])
    depth[20:60, 20:60] = 2000
    assert not BuiltinSegmenter().embed(Frame(0, 0.0, np.zeros((120, 160, 3), np.uint8), depth)).arrays[
        "unmeasured"].any()  # without wide holes nothing is unmeasured, not even the farthest pixels


def test_a_click_leaves_out_the_floor_strip_that_joins_things_standing_on_it():
    """Two 'cows' stand on a strip of floor seen edge-on, all at one depth: a click on one is that one, without
    the strip (which a click surface that keeps the strip spreads along: 888 of its pixels, IoU 0.89)."""
    color = np.full((240, 320, 3), 60, np.uint8)
    depth = np.full((240, 320), 6000, np.uint16)
    first, second = np.zeros((240, 320), bool), np.zeros((240, 320), bool)
    first[60:150, 40:120], second[60:150, 200:280] = True, True
    for cow in (first, second):
        color[cow], depth[cow] = 230, 3000
    strip = np.zeros((240, 320), bool)
    strip[150:158, 10:310] = True  # the floor, 8 px high
    color[strip], depth[strip] = 140, 3000
    segmenter = BuiltinSegmenter()
    proposal = segmenter.propose(segmenter.embed(Frame(0, 0.0, color, depth)), Prompts(positive=((80.0, 100.0),)))
    assert iou(proposal.mask, first) > 0.97 and not (proposal.mask & (second | strip)).any()


def demo_objects(segmenter, indices, seed=0):
    """(embedding, label value, exact mask) of each object over 0.5 % of the frame on the large demo frames
    (of the demo scene of ``seed``)."""
    from labeling.demo import DemoScene, render_frame

    scene = DemoScene.build(seed)
    for index in indices:
        rendered = render_frame(scene, index, "large")
        embedding = segmenter.embed(Frame(index, 0.0, rendered.color, rendered.depth))
        for value in np.unique(rendered.labels):
            truth = rendered.labels == value
            if value != 0 and np.count_nonzero(truth) >= 0.005 * truth.size:
                yield embedding, value, truth


def test_out_of_range_background_between_a_cows_legs_is_not_taken_for_the_cow():
    """Seed-1 demo frames 6, 18 and 30: the wall behind the walking cow is out of range, and between its legs
    that unmeasured area is cut off from the rest by the floor strip, so it looked like a surface of its own in
    the box (IoU 0.24, 0.49, 0.50); wide areas out of range inside the frame are no surface (0.93, 0.87, 0.91)."""
    from labeling.demo.scene import FIRST_COW
    from labeling.segmenters.evaluation import box_of

    segmenter = BuiltinSegmenter()
    walking = [(embedding, truth) for embedding, value, truth in demo_objects(segmenter, (6, 18, 30), seed=1)
               if value == FIRST_COW + 2]  # the cow walking against the robot
    assert len(walking) == 3
    for embedding, truth in walking:
        assert iou(segmenter.propose(embedding, Prompts(box=box_of(truth))).mask, truth) > 0.8


def test_a_first_click_on_silage_takes_the_whole_windrow_whatever_its_stains():
    """Silage lies on the feed table without a depth step, so the click's surface is cut by colour. In the demo
    scene of seed 1 its stains drift far from the clicked colour: a fixed colour range around the click kept
    IoU 0.74 (frame 18) and 0.07 (frame 66); two colour clusters over the surface keep 0.985 and 0.999."""
    from labeling.demo.scene import SILAGE
    from labeling.segmenters.evaluation import next_click

    segmenter = BuiltinSegmenter()
    silage = [(embedding, truth) for embedding, value, truth in demo_objects(segmenter, (18, 66), seed=1)
              if value == SILAGE]
    assert len(silage) == 2
    for embedding, truth in silage:
        click, _ = next_click(np.zeros_like(truth), truth)
        assert iou(segmenter.propose(embedding, Prompts(positive=(click,))).mask, truth) > 0.95


def test_one_box_per_object_on_demo_frames():
    from labeling.demo.scene import FIRST_COW, SILAGE
    from labeling.segmenters.evaluation import box_of

    segmenter = BuiltinSegmenter()
    scores = {"cow": [], "silage": []}
    for embedding, value, truth in demo_objects(segmenter, (0, 24, 48)):
        proposal = segmenter.propose(embedding, Prompts(box=box_of(truth)))
        scores["silage" if value == SILAGE else "cow"].append(iou(proposal.mask, truth))
        assert value == SILAGE or value >= FIRST_COW
    assert len(scores["cow"]) >= 5 and np.mean(scores["cow"]) >= 0.78
    assert np.mean(scores["silage"]) >= 0.99


def test_clicks_needed_on_a_demo_frame():
    """The standard protocol (clicks at the centre of the largest error, each refining the last proposal):
    one click segments the silage, and the cows need few clicks."""
    from labeling.demo.scene import SILAGE
    from labeling.segmenters.evaluation import click_ious, clicks_needed

    segmenter = BuiltinSegmenter()
    cows = []
    for embedding, value, truth in demo_objects(segmenter, (18,)):
        ious = click_ious(segmenter, embedding, truth, max_clicks=10, stop_at=0.9)
        if value == SILAGE:
            assert clicks_needed(ious, 0.9, 10) == 1
        else:
            cows.append(clicks_needed(ious, 0.85, 10))
    assert len(cows) >= 3 and np.mean(cows) <= 4.0 and max(cows) <= 6


def test_clicks_after_a_box_correct_it_near_themselves():
    """The simulated annotator's corrective clicks after a box (3 at most, until 90 % IoU) on frames with cows
    in front of others. Where the box found its cow (IoU >= 0.5), no click may cost more than 0.1 IoU: a negative
    click on a sliver of the cow behind once took the boxed cow's head with it (0.80 -> 0.21), because what
    it probably removed far from itself was removed for certain. Measured mean IoU 0.82 from the boxes, 0.89
    after the clicks (frames 0, 24, 48)."""
    from labeling.demo.scene import SILAGE
    from labeling.segmenters.evaluation import annotated, box_of

    segmenter = BuiltinSegmenter()
    boxed, corrected = [], []
    for embedding, value, truth in demo_objects(segmenter, (0, 24, 30, 48)):
        if value == SILAGE:
            continue
        ious = [iou(p.mask, truth) for p in annotated(segmenter, embedding, truth, box_of(truth), 3, 0.9)]
        boxed.append(ious[0])
        corrected.append(ious[-1])
        if ious[0] >= 0.5:
            assert min(np.diff(ious), default=0.0) > -0.1, ious
    assert len(boxed) >= 8 and np.mean(corrected) >= np.mean(boxed) + 0.05


def test_a_click_after_a_box_only_grows_or_only_shrinks_the_mask():
    """Cows eating side by side along a long alley (the 500-frame demo scene, frames 312 and 348). With a box, a
    positive click may only add to the mask and a negative one only take away, each near itself, and a negative
    click competes with the mask far from it even after positive ones: a negative click on a sliver of the
    neighbour took the body of the boxed cow with it (0.84 -> 0.20 and 0.85 -> 0.48 IoU), GrabCut rerun after a
    positive click dropped a leg (0.76 -> 0.64). Measured with the rule: no step below -0.02, mean 0.61 -> 0.79."""
    from labeling.demo import DemoScene, render_frame
    from labeling.demo.scene import FIRST_COW
    from labeling.segmenters.evaluation import annotated, box_of

    segmenter = BuiltinSegmenter()
    scene = DemoScene.build(0, 500)
    boxed, corrected = [], []
    for index in (312, 348):
        rendered = render_frame(scene, index, "small")
        embedding = segmenter.embed(Frame(index, 0.0, rendered.color, rendered.depth))
        for value in np.unique(rendered.labels[rendered.labels >= FIRST_COW]):
            truth = rendered.labels == value
            if np.count_nonzero(truth) < 0.005 * truth.size:
                continue
            proposals = annotated(segmenter, embedding, truth, box_of(truth), 3, 0.9)
            ious = [iou(p.mask, truth) for p in proposals]
            boxed.append(ious[0])
            corrected.append(ious[-1])
            assert min(np.diff(ious), default=0.0) > -0.05, (index, value, ious)
            for before, after in zip(proposals, proposals[1:]):
                lost, gained = before.mask & ~after.mask, after.mask & ~before.mask
                assert min(np.count_nonzero(lost), np.count_nonzero(gained)) <= 0.02 * np.count_nonzero(truth)
    assert len(boxed) >= 4 and np.mean(corrected) >= np.mean(boxed) + 0.1


def test_the_enclosed_reading_is_a_second_choice_that_separates_overlapping_cows():
    """Frames 6, 30 and 36 have cows in front of others at the frame's edge; measured mean IoU 0.60 for the
    first choice and 0.72 for the second (the silage stays at 0.985)."""
    from labeling.demo.scene import SILAGE
    from labeling.segmenters.evaluation import box_of

    segmenter = BuiltinSegmenter()
    cows, silage = [], []
    for embedding, value, truth in demo_objects(segmenter, (6, 30, 36)):
        first, second = (segmenter.propose(embedding, Prompts(box=box_of(truth), choice=k)) for k in (0, 1))
        assert first.choices == second.choices == 2 and (first.choice, second.choice) == (0, 1)
        third = segmenter.propose(embedding, Prompts(box=box_of(truth), choice=2))
        assert third.choice == 0 and np.array_equal(third.mask, first.mask)  # past the last choice it starts over
        (silage if value == SILAGE else cows).append((iou(first.mask, truth), iou(second.mask, truth)))
        refined = segmenter.propose(embedding, Prompts(box=box_of(truth), choice=1), second)
        assert refined.choices == 1  # refining follows the previous mask: nothing to choose
    cows, silage = np.array(cows), np.array(silage)
    assert len(cows) >= 8 and cows[:, 1].mean() > cows[:, 0].mean() + 0.05
    assert silage[:, 1].min() > 0.97


def test_neck_rails_and_posts_are_found_and_kept_out_of_proposals():
    """Measured on frames 0, 36 and 72: precision 1.00, recall 0.52-0.83 of the steel's pixels."""
    from labeling.demo import DemoScene, render_frame
    from labeling.demo.raycast import cast
    from labeling.demo.render import camera_rays, intrinsics
    from labeling.demo.scene import FIRST_COW, Cylinder
    from labeling.segmenters.evaluation import box_of

    scene, segmenter = DemoScene.build(0), BuiltinSegmenter()
    steel = [p for p in scene.static if isinstance(p, Cylinder)]
    for index in (0, 36, 72):
        rendered = render_frame(scene, index, "large")
        hits = cast(steel, scene.world_from_camera(float(scene.times()[index])), camera_rays(intrinsics("large")))
        truth = np.isfinite(hits.depth) & (np.abs(hits.depth - rendered.true_depth) < 1e-4)
        embedding = segmenter.embed(Frame(index, 0.0, rendered.color, rendered.depth))
        found = embedding.arrays["rails"].astype(bool)
        truth = cv2.resize(truth.astype(np.uint8), found.shape[::-1], interpolation=cv2.INTER_NEAREST) > 0
        assert np.count_nonzero(found & truth) >= 0.98 * np.count_nonzero(found)
        assert np.count_nonzero(found & truth) >= 0.45 * np.count_nonzero(truth)
        on_rail = cv2.resize(found.astype(np.uint8), rendered.labels.shape[::-1], interpolation=cv2.INTER_NEAREST) > 0
        ys, xs = np.nonzero(on_rail)
        assert segmenter.propose(embedding, Prompts(positive=((xs[0], ys[0]),))).mask[ys[0], xs[0]]  # asked for
        for value in np.unique(rendered.labels[rendered.labels >= FIRST_COW]):
            proposal = segmenter.propose(embedding, Prompts(box=box_of(rendered.labels == value)))
            assert not np.any(proposal.mask & cv2.erode(on_rail.astype(np.uint8), np.ones((5, 5))).astype(bool))
