"""The command line of shared work: authors in `annotations` and `info`, `claim` and `claims`."""

from __future__ import annotations

import json

from app.cli import main
from tests.support.labeled_project import make_project


def test_authors_progress_and_claims_from_the_command_line(tmp_path, capsys, monkeypatch):
    folder = tmp_path / "p"
    make_project(folder, {"alley": 6}, labeled=0.0).close()
    monkeypatch.setenv("BARNLAB_USER", "anna")
    for frame in ("1", "2"):
        assert main(["label", str(folder), "--run", "alley", "--frame", frame, "--class", "cow",
                     "--box", "5,5,40,30"]) == 0
    monkeypatch.setenv("BARNLAB_USER", "greta")
    assert main(["label", str(folder), "--run", "alley", "--frame", "2", "--class", "silage",
                 "--box", "0,30,63,47"]) == 0
    capsys.readouterr()

    assert main(["annotations", str(folder), "--run", "alley", "--frame", "2"]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines()[1:]]
    assert [(row[1], row[-3]) for row in rows] == [("cow", "anna"), ("silage", "greta")]
    assert main(["annotations", str(folder), "--run", "alley", "--frame", "2", "--json"]) == 0
    assert [a["author"] for a in json.loads(capsys.readouterr().out)] == ["anna", "greta"]

    assert main(["info", str(folder)]) == 0
    assert "annotators: anna: 2 frames, 2 annotations; greta: 1 frames, 1 annotations" in capsys.readouterr().out
    assert main(["info", str(folder), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["annotators"] == [
        {"user": "anna", "annotations": 2, "frames": 2}, {"user": "greta", "annotations": 1, "frames": 1}]

    assert main(["export", str(folder), str(tmp_path / "coco"), "--format", "coco"]) == 0
    exported = json.loads((tmp_path / "coco" / "annotations.json").read_text())
    assert sorted(a["author"] for a in exported["annotations"]) == ["anna", "anna", "greta"]

    assert main(["claim", str(folder), "--run", "alley", "--frame", "4"]) == 0
    capsys.readouterr()
    assert main(["claim", str(folder), "--run", "alley", "--frame", "4"]) == 0
    assert capsys.readouterr().out == "claimed alley frame 4 for greta\n"
    monkeypatch.setenv("BARNLAB_USER", "anna")
    assert main(["claim", str(folder), "--run", "alley", "--frame", "4"]) == 1
    assert ("alley frame 4 is in progress: greta; pick another frame or wait until it is released "
            "(or 10 idle minutes pass)") in capsys.readouterr().err
    assert main(["claims", str(folder)]) == 0
    assert capsys.readouterr().out == "alley frame 4: in progress: greta (last active 0 min ago)\n"
    assert main(["claim", str(folder), "--run", "alley", "--frame", "9"]) == 1
    assert "run 'alley' has no frame 9 (frames 0-5)" in capsys.readouterr().err
    monkeypatch.setenv("BARNLAB_USER", "greta")
    assert main(["claim", str(folder), "--run", "alley", "--frame", "4", "--release"]) == 0
    capsys.readouterr()
    assert main(["claims", str(folder), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == []
