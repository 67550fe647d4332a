"""`barnlab annotations`: a frame's annotations listed (an undecodable one flagged) and one deleted by id."""

from __future__ import annotations

import json
import sqlite3

import numpy as np

from app.cli import main
from labeling.project import Project
from labeling.run import FrameRef, Intrinsics, Run


def test_list_flags_a_mask_that_does_not_fit_and_delete_removes_only_it(tmp_path, capsys):
    folder = tmp_path / "p"
    with Project.create(folder) as project:
        project.add_run(Run("r", Intrinsics(40, 30, 30.0, 30.0, 20.0, 15.0), 1000.0,
                            [FrameRef(i, float(i), tmp_path / f"{i}.png") for i in range(3)]))
        mask = np.zeros((30, 40), bool)
        mask[5:15, 10:30] = True
        good = project.add_annotation("r", 1, "cow", mask, "manual")
        other = project.add_annotation("r", 2, "silage", mask, "manual")
    db = sqlite3.connect(folder / "barnlab.sqlite")  # as an older barnlab stored it, unchecked
    bad_id = db.execute("INSERT INTO annotations (frame_id, class_id, rle, area, source, prompts, created, updated)"
                        " VALUES (2, 1, ?, 30800000, 'imported', '{}', 0, 0)",
                        (json.dumps({"size": [30, 40], "counts": "!!!!garbage~~~~"}),)).lastrowid
    db.commit()
    db.close()
    where = [str(folder), "--run", "r", "--frame", "1"]

    assert main(["annotations", *where]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["id", "class", "source", "area", "bbox", "x,y,w,h", "author", "updated"]
    assert lines[1].split()[:5] == [str(good.id), "cow", "manual", "200", "10,5,20,10"]
    assert f"{bad_id} cow" in lines[2] and "INVALID: compressed RLE holds '!'" in lines[2]
    assert f"--delete {bad_id}" in lines[2]
    assert main(["annotations", *where, "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert [(a["id"], a["bbox"], a["problem"] is None) for a in listed] == [
        (good.id, [10.0, 5.0, 20.0, 10.0], True), (bad_id, None, False)]

    assert main(["annotations", *where, "--delete", str(other.id)]) == 1
    assert f"run 'r' frame 1 has no annotation {other.id} (its annotations: {good.id}, {bad_id})" \
        in capsys.readouterr().err
    assert main(["annotations", *where, "--delete", str(bad_id)]) == 0
    assert f"deleted annotation {bad_id} (cow, imported, 30800000 pixels) from r frame 1" in capsys.readouterr().out
    with Project.open(folder) as project:
        assert [a.id for a in project.annotations()] == [good.id, other.id]
        assert project.integrity_check() == "ok"
    assert main(["annotations", str(folder), "--run", "r", "--frame", "3"]) == 1
    assert "run 'r' has no frame 3 (frames 0-2)" in capsys.readouterr().err
    assert main(["annotations", str(folder), "--run", "r", "--frame", "0"]) == 0
    assert capsys.readouterr().out == "r frame 0 has no annotations\n"
