"""`barnlab models`, `barnlab embed` and `barnlab label` on real projects (TUM fr3 import, demo frames)."""

import re

import cv2
import numpy as np
import pytest

import tests.support.doubles.sam_onnx as doubles
from app.cli import main
from tests.support.demo_subset import demo_subset_project
from labeling.demo.demo_run import exact_masks
from labeling.errors import Cancelled
from labeling.segmenting import embed_run
from labeling.project import Project
from labeling.segmenters.base import Prompts
from labeling.segmenters.builtin import BuiltinSegmenter
from labeling.segmenters.cache import EmbeddingCache
from labeling.segmenters.evaluation import box_of, iou
from labeling.segmenters.model_hash import file_sha256
from labeling.segmenters.throughput import Throughput


@pytest.fixture
def fr3_project(tmp_path, fr3_walking):
    folder = tmp_path / "fr3"
    assert main(["new", str(folder)]) == 0
    assert main(["import", str(folder), str(fr3_walking), "--name", "fr3"]) == 0
    return folder


def test_label_embeds_on_demand_and_writes_the_mask(fr3_project, fr3_walking, tmp_path, capsys):
    people = cv2.imread(str(next((fr3_walking / "mask").glob("*.png"))), cv2.IMREAD_UNCHANGED) == 0
    count, labels = cv2.connectedComponents(people.astype(np.uint8))
    standing = labels == labels[240, 560]
    x0, y0, x1, y1 = (int(v) for v in box_of(standing))
    out = tmp_path / "out" / "person.png"
    with Project.open(fr3_project) as project:
        project.add_class("person", "#ffe119", 3)
        assert not EmbeddingCache(project.cache_dir, BuiltinSegmenter()).has("fr3", 0)
    code = main(["label", str(fr3_project), "--run", "fr3", "--frame", "0", "--class", "person",
                 "--box", f"{x0},{y0},{x1},{y1}", "--point", "560,200,1", "--write-mask", str(out)])
    assert code == 0 and "saved annotation" in capsys.readouterr().out
    written = cv2.imread(str(out), cv2.IMREAD_UNCHANGED)
    assert written.dtype == np.uint8 and set(np.unique(written)) <= {0, 255}
    with Project.open(fr3_project) as project:
        (annotation,) = project.annotations("fr3", 0, "person")
        assert annotation.source == "prompt"
        assert Prompts.from_json(annotation.prompts) == Prompts(((560.0, 200.0),), (), (x0, y0, x1, y1))
        assert np.array_equal(annotation.mask(), written == 255)
        assert iou(annotation.mask(), standing) > 0.6
        assert EmbeddingCache(project.cache_dir, BuiltinSegmenter()).has("fr3", 0)


def test_label_keeps_the_chosen_mask(fr3_project, capsys):
    box = "520,100,620,470"
    with Project.open(fr3_project) as project:
        project.add_class("person", "#ffe119", 3)
    for choice in (1, 2):
        assert main(["label", str(fr3_project), "--run", "fr3", "--frame", "0", "--class", "person",
                     "--box", box, "--choice", str(choice)]) == 0
        assert f"mask {choice} of 2" in capsys.readouterr().out
    with Project.open(fr3_project) as project:
        first, second = sorted(project.annotations("fr3", 0, "person"), key=lambda a: a.id)
        assert [a.prompts["choice"] for a in (first, second)] == [0, 1]  # the mask stored is kept
        assert first.prompts["choices"] == second.prompts["choices"] == 2
        assert not np.array_equal(first.mask(), second.mask())
    for choice in (3, 5):  # past the last choice is an error, not another choice
        assert main(["label", str(fr3_project), "--run", "fr3", "--frame", "0", "--class", "person",
                     "--box", box, "--choice", str(choice)]) == 1
        assert (f"segmenter offers 2 mask(s) for these prompts on frame 0, so there is no choice {choice}; "
                "nothing was saved (--choice)\n") in capsys.readouterr().err
    assert main(["label", str(fr3_project), "--run", "fr3", "--frame", "0", "--class", "person",
                 "--box", box, "--choice", "0"]) != 0
    assert "--choice counts from 1" in capsys.readouterr().err
    with Project.open(fr3_project) as project:
        assert len(project.annotations("fr3", 0, "person")) == 2


def test_label_reports_user_errors(fr3_project, capsys):
    assert main(["label", str(fr3_project), "--run", "fr3", "--frame", "0", "--class", "cow"]) == 1
    assert "no prompt given" in capsys.readouterr().err
    assert main(["label", str(fr3_project), "--run", "fr3", "--frame", "0", "--class", "cow",
                 "--box", "10,10,900,50"]) == 1
    assert "outside the 640x480 frame" in capsys.readouterr().err
    assert main(["label", str(fr3_project), "--run", "fr3", "--frame", "0", "--class", "cow",
                 "--point", "10,10,1", "--model", "nope", "--models", str(fr3_project)]) == 1
    assert "no segmenter named 'nope'" in capsys.readouterr().err
    assert main(["label", str(fr3_project), "--run", "fr3", "--frame", "0", "--class", "cow",
                 "--point", "10,10,1", "--model", "nope", "--models", "/nonexistent"]) == 1
    assert capsys.readouterr().err == "barnlab: error: /nonexistent: models folder is missing\n"


def test_throughput_counts_computed_frames_and_tells_the_time_left():
    now = [0.0]
    rate = Throughput(clock=lambda: now[0])
    assert rate.describe(10) == "" and rate.per_minute is None
    for seconds in (2.0, 4.0):  # two frames, 3 s each on average
        rate.start()
        now[0] += seconds
        rate.done()
    assert rate.per_minute == pytest.approx(20.0)
    assert rate.describe(40) == "20.0 frames/min, about 2 min left"
    assert rate.describe(5) == "20.0 frames/min, about 15 s left"
    assert rate.describe(0) == "20.0 frames/min"


def test_embed_is_resumable_and_label_uses_the_cache(tmp_path, capsys):
    project, _ = demo_subset_project(tmp_path / "demo", [0, 8, 16], labeled=())
    segmenter = BuiltinSegmenter()

    def stop_after_first(done, total, text):
        if done == 1:
            raise Cancelled("embedding")

    with pytest.raises(Cancelled):
        embed_run(project, "demo", segmenter, stop_after_first)
    cache = EmbeddingCache(project.cache_dir, segmenter)
    assert [cache.has("demo", i) for i in range(3)] == [True, False, False]
    assert not list(cache.folder.rglob("*.tmp"))
    project.close()
    assert main(["embed", str(tmp_path / "demo"), "--run", "demo"]) == 0
    printed = capsys.readouterr()
    assert "2 embedded, 1 already cached" in printed.out
    assert re.search(r"2 embedded, 1 cached \d+\.\d frames/min", printed.err)  # the progress bar's last line
    assert all(cache.has("demo", i) for i in range(3))

    with Project.open(tmp_path / "demo") as project:
        truth = max(exact_masks(project.run("demo"), 1)["cow"], key=np.count_nonzero)
    box = ",".join(str(int(v)) for v in box_of(truth))
    assert main(["label", str(tmp_path / "demo"), "--run", "demo", "--frame", "1", "--class", "cow",
                 "--box", box]) == 0
    with Project.open(tmp_path / "demo") as project:
        (annotation,) = project.annotations("demo", 1, "cow")
        assert iou(annotation.mask(), truth) > 0.45


def test_models_lists_builtin_and_onnx_pairs(tmp_path, capsys, monkeypatch):
    doubles.write_pair(tmp_path, "tiny-sam2", "sam2")
    doubles.sam1_decoder(tmp_path / "half.decoder.onnx")
    monkeypatch.setenv("BARNLAB_MODELS", str(tmp_path))
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    assert f"models folder: {tmp_path}" in out
    assert next(l for l in out.splitlines() if l.startswith("builtin")).split() == ["builtin", "colour+depth", "CPU"]
    line = next(l for l in out.splitlines() if l.startswith("tiny-sam2"))
    assert "sam2" in line and ("CPU" in line or "CUDA" in line)
    assert "half.encoder.onnx is missing" in out
    assert main(["models", "--models", str(tmp_path / "nonexistent")]) == 1
    assert capsys.readouterr().err == f"barnlab: error: {tmp_path / 'nonexistent'}: models folder is missing\n"


def test_label_with_half_a_model_names_the_missing_file(tmp_path, capsys):
    project, _ = demo_subset_project(tmp_path / "demo", [0], labeled=())
    project.close()
    models = tmp_path / "models"
    doubles.write_pair(models, "whole", "sam1")
    (models / "whole.encoder.onnx").rename(models / "half.encoder.onnx")
    for name, missing in (("half", "half.decoder.onnx"), ("whole", "whole.encoder.onnx")):
        assert main(["label", str(tmp_path / "demo"), "--run", "demo", "--frame", "0", "--class", "cow",
                     "--point", "100,100,1", "--model", name, "--models", str(models)]) == 1
        assert capsys.readouterr().err == (f"barnlab: error: {models / missing}: is missing: segmenter {name!r} "
                                           f"needs both {name}.encoder.onnx and {name}.decoder.onnx\n")


def test_embed_and_label_with_a_sam_onnx_double(fr3_project, tmp_path, capsys):
    models = tmp_path / "models"
    doubles.write_pair(models, "tiny-sam1", "sam1")
    assert main(["embed", str(fr3_project), "--model", "tiny-sam1", "--models", str(models)]) == 0
    assert "1 embedded, 0 already cached" in capsys.readouterr().out
    (folder,) = (fr3_project / "cache" / "embeddings").iterdir()  # named by the model, contract and content hash
    digest = file_sha256(models / "tiny-sam1.encoder.onnx")
    assert folder.name.startswith("tiny-sam1-sam1-") and folder.name.endswith(digest[:16])
    assert (folder / "fr3" / "000000.npz").is_file()
    out = tmp_path / "disk.png"
    assert main(["label", str(fr3_project), "--run", "fr3", "--frame", "0", "--class", "cow", "--point", "400,300,1",
                 "--model", "tiny-sam1", "--models", str(models), "--write-mask", str(out)]) == 0
    mask = cv2.imread(str(out), cv2.IMREAD_UNCHANGED) == 255
    ys, xs = np.nonzero(mask)  # the double's disk: radius 40 in SAM's frame, 25 px in this 640x480 frame
    assert mask[300, 400] and abs(xs.mean() - 400) < 1.5 and abs(ys.mean() - 300) < 1.5
    assert 20 < (xs.max() - xs.min()) / 2 < 30
    with Project.open(fr3_project) as project:
        (annotation,) = project.annotations("fr3", 0, "cow")
        assert annotation.prompts["segmenter"] == "tiny-sam1"
