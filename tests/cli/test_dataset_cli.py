"""`barnlab split`, `splits`, `export` and `import-coco` end to end on a generated project."""

from __future__ import annotations

import json

from app.cli import main
from tests.support.labeled_project import make_project
from labeling.project import Project


def test_split_export_import_commands(tmp_path, capsys):
    make_project(tmp_path / "p", {"a": 20, "b": 16, "c": 6}, size=(32, 40), seed=4).close()
    project_dir = str(tmp_path / "p")
    assert main(["split", project_dir, "--name", "cv", "--folds", "4", "--buffer", "1", "--test-run", "c"]) == 0
    out = capsys.readouterr().out
    assert "stored split 'cv': blocks, 4 folds, buffer 1 frames, test runs: c, seed 0" in out
    assert "   - test          6" in out
    assert main(["split", project_dir, "--name", "cv"]) == 1
    assert "a split named 'cv' exists; replace it or choose another name (--force)" in capsys.readouterr().err
    assert main(["split", project_dir, "--name", "many", "--folds", "10"]) == 1
    assert "'c' has 6 annotated frames, fewer than the 10 folds; use 6 folds or fewer, or make 'c' a test run " \
           "(--folds)" in capsys.readouterr().err
    assert main(["split", project_dir, "--name", "runs", "--mode", "leave-one-run-out", "--buffer-seconds", "0.5",
                 "--json"]) == 0
    planned = json.loads(capsys.readouterr().out)
    assert planned["params"]["folds"] == 3 and planned["params"]["buffer_seconds"] == 0.5

    assert main(["splits", project_dir, "--json"]) == 0
    assert [s["name"] for s in json.loads(capsys.readouterr().out)] == ["cv", "runs"]
    assert main(["splits", project_dir, "--show", "cv", "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert shown["timeline"]["0"]["c"] == [[0, 5, "test"]] and len(shown["balance"]["rows"]) == 4 * 3 + 1
    assert main(["splits", project_dir, "--delete", "runs"]) == 0
    assert main(["splits", project_dir, "--show", "runs"]) == 1
    assert "no split named 'runs'" in capsys.readouterr().err

    out_dir = tmp_path / "coco"
    assert main(["export", project_dir, str(out_dir), "--format", "coco", "--split", "cv"]) == 0
    captured = capsys.readouterr()
    assert "exported 42 frames" in captured.out and "export [" in captured.err
    assert main(["export", project_dir, str(out_dir), "--format", "semantic"]) == 1
    assert "exists and is not empty; choose another folder or replace it (--force)" in capsys.readouterr().err

    with Project.open(project_dir) as project:
        expected = len(project.annotations(run="c"))
        for a in project.annotations(run="c"):
            project.delete_annotation(a.id)
    assert main(["import-coco", project_dir, str(out_dir / "test.json"), "--run", "c"]) == 0
    assert f"imported {expected} annotations" in capsys.readouterr().out
