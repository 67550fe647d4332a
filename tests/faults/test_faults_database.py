"""Fault injection on the project database, through the `barnlab` command line.

Files that are no barnlab database, a read-only project, damaged pages, several
writers at once and a full disk. Each fault gives one clear line and a non-zero
exit, leaves the database as it was and passes sqlite's integrity check. The
read-only project and the full disk come from ``fault_mounts``, the writers from
``concurrent_writers``.
"""

from __future__ import annotations

import json
import os
import shutil
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from concurrent_writers import race
from fault_mounts import fill_disk, read_only, small_disk
from tests.support.labeled_project import make_project
from labeling import masks
from labeling.project import Project
from labeling.project_schema import SCHEMA_VERSION
from labeling.splits import SplitPlan, plan_split, save_split
from tests.support.app_gui import isolated_settings  # noqa: F401 (autouse fixture: the app's settings stay in tmp_path)

DB = "barnlab.sqlite"
LABEL = ["label", "--run", "a", "--frame", "0", "--class", "cow", "--box", "10,10,110,80"]
PAGE = 4096


@pytest.fixture(scope="module")
def template(tmp_path_factory) -> Path:
    """A labeled project (two runs of 12 frames, masks on each) with one stored split."""
    folder = tmp_path_factory.mktemp("template") / "p"
    with make_project(folder, {"a": 12, "b": 12}, size=(96, 128)) as project:
        save_split(project, "s", plan_split(project, SplitPlan(folds=3)))
    return folder


@pytest.fixture
def project(template, tmp_path) -> Path:
    return Path(shutil.copytree(template, tmp_path / "p"))


def barnlab(capsys, *args) -> tuple[int, str, str]:
    """Run the CLI in this process: (exit status, stdout, stderr)."""
    capsys.readouterr()
    rc = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return rc, out, err


def assert_one_error_line(rc: int, err: str, *phrases: str) -> None:
    """Exit non-zero with one error line, and nothing after it (a progress bar may come before it)."""
    assert rc != 0 and err.count("barnlab: error: ") == 1 and "Traceback" not in err, err
    line = err[err.index("barnlab: error: "):]
    assert line.endswith("\n") and "\n" not in line[:-1], err
    for phrase in phrases:
        assert phrase in line, (phrase, line)


def snapshot(folder: Path) -> tuple[str, list[str]]:
    """sqlite's integrity check and the whole dump of the project's (existing) database."""
    db = sqlite3.connect(f"{(folder / DB).as_uri()}?mode=rw", uri=True)  # rw: closing it removes the WAL files
    try:
        return db.execute("PRAGMA integrity_check").fetchone()[0], list(db.iterdump())
    finally:
        db.close()


def annotation_count(folder: Path) -> int:
    db = sqlite3.connect(folder / DB)
    try:
        return db.execute("SELECT count(*) FROM annotations").fetchone()[0]
    finally:
        db.close()


# ----- files that are no barnlab database ----------------------------------------------------------

def _sqlite(folder: Path, script: str, fresh: bool = True) -> None:
    """Run ``script`` on the project's database file, on a new empty one with ``fresh``."""
    if fresh:
        (folder / DB).unlink()
    db = sqlite3.connect(folder / DB)
    db.executescript(script)
    db.close()


def _no_database(folder: Path) -> None:
    (folder / DB).unlink()
    (folder / "runs").mkdir()


BAD_FILES = {
    "zero bytes": (lambda f: (f / DB).write_bytes(b""), "is empty (0 bytes)"),
    "zero bytes beside cache/": (lambda f: (f / DB).write_bytes(b""),
                                 "the folder holds cache/, so the project's database was lost"),
    "missing beside runs/": (_no_database, "is missing, though the folder holds cache/ and runs/"),
    "garbage": (lambda f: (f / DB).write_bytes(os.urandom(8192)), "not a barnlab database (not an SQLite file)"),
    "sqlite without tables": (lambda f: _sqlite(f, "CREATE TABLE x (y); DROP TABLE x"),
                              "is an SQLite database but not a barnlab project (no tables)"),
    "other sqlite": (lambda f: _sqlite(f, "CREATE TABLE notes (x); PRAGMA user_version = 3"),
                     "is an SQLite database but not a barnlab project (tables: notes)"),
    "newer schema": (lambda f: _sqlite(f, "PRAGMA user_version = 99", fresh=False),
                     f"was written by a newer barnlab (schema 99, this one knows {SCHEMA_VERSION})"),
    "lost table": (lambda f: _sqlite(f, "DROP TABLE split_roles", fresh=False), "lacks the tables split_roles"),
}


@pytest.mark.parametrize("case", BAD_FILES)
def test_a_file_that_is_no_barnlab_database_is_refused_and_left_alone(project, tmp_path, capsys, case):
    make, phrase = BAD_FILES[case]
    if case == "zero bytes":
        shutil.rmtree(project / "cache")
    make(project)
    before = (project / DB).read_bytes() if (project / DB).exists() else None
    for command in (["info"], ["splits"], LABEL, ["split", "--name", "t"], ["check"],
                    ["export", tmp_path / "out", "--format", "coco"]):
        rc, _, err = barnlab(capsys, command[0], project, *command[1:])
        assert_one_error_line(rc, err, phrase)
        assert ((project / DB).read_bytes() if (project / DB).exists() else None) == before, command
        assert not (tmp_path / "out").exists()
    assert sorted(p.name for p in project.iterdir() if p.name.startswith(DB)) == ([DB] if before is not None else [])


def test_only_new_creates_a_database(tmp_path, capsys):
    folder = tmp_path / "p"
    rc, _, err = barnlab(capsys, "info", folder)
    assert_one_error_line(rc, err, "is not a barnlab project (no barnlab.sqlite)")
    assert not folder.exists()
    assert barnlab(capsys, "new", folder)[0] == 0
    assert sorted(p.name for p in folder.iterdir()) == ["barnlab.sqlite", "cache"]  # no staging file left
    integrity, dump = snapshot(folder)
    assert integrity == "ok" and any("INSERT INTO \"classes\"" in line for line in dump)
    rc, _, err = barnlab(capsys, "new", folder)
    assert_one_error_line(rc, err, "already exists; a new project never replaces a project database")
    assert snapshot(folder) == (integrity, dump)
    (folder / DB).write_bytes(b"")
    assert_one_error_line(*barnlab(capsys, "new", folder)[::2], "already exists")
    assert (folder / DB).read_bytes() == b""


# ----- a read-only project -------------------------------------------------------------------------

READING = [["info"], ["info", "--json"], ["splits"], ["splits", "--show", "s"], ["check"],
           ["annotations", "--run", "a", "--frame", "0"]]
WRITING = [LABEL, ["split", "--name", "t"], ["splits", "--delete", "s"], ["embed"],
           ["propagate", "--run", "a", "--from", "0", "--to", "1"], ["reconstruct", "--run", "a"],
           ["volume", "--run", "a"], ["import-coco", "{coco}"], ["annotations", "--run", "a", "--frame", "0",
                                                                  "--delete", "1"]]


def test_read_only_project_reads_and_refuses_writes(project, tmp_path, capsys):
    rc, info, _ = barnlab(capsys, "info", project, "--json")
    coco = tmp_path / "coco.json"
    assert barnlab(capsys, "export", project, tmp_path / "writable", "--format", "coco")[0] == 0
    shutil.copy(next((tmp_path / "writable").rglob("*.json")), coco)
    before = snapshot(project)
    with read_only(project) as view:
        assert not os.access(view / DB, os.W_OK) and not list(view.glob(DB + "-*"))  # no -wal, no -shm
        for command in READING:
            rc, out, err = barnlab(capsys, command[0], view, *command[1:])
            assert rc == 0 and not err, (command, err)
        assert json.loads(barnlab(capsys, "info", view, "--json")[1])["runs"] == json.loads(info)["runs"]
        rc, out, err = barnlab(capsys, "export", view, tmp_path / "out", "--format", "coco", "--split", "s")
        assert rc == 0, err
        exported = sum(len(json.loads(p.read_text())["annotations"]) for p in (tmp_path / "out").rglob("*.json")
                       if "annotations" in json.loads(p.read_text()))
        assert exported > 0
        for command in WRITING:
            rc, _, err = barnlab(capsys, command[0], view, *[str(a).format(coco=coco) for a in command[1:]])
            assert_one_error_line(rc, err, "the project is read-only")
        rc, _, err = barnlab(capsys, "new", view / "new")
        assert_one_error_line(rc, err, f"{view / 'new'}: cannot hold a new project")
    assert snapshot(project) == before and before[0] == "ok"


def test_read_only_project_with_wal_files_reads_the_latest_rows(project, tmp_path, capsys):
    """Another connection (the app, say) holds the WAL open: a read-only view still sees its commits."""
    writer = Project.open(project)
    writer.add_class("calf", "#ffe119", 3)
    assert (project / (DB + "-wal")).stat().st_size > 0
    with read_only(project) as view:
        try:
            rc, out, err = barnlab(capsys, "info", view, "--json")
            assert rc == 0, err
            assert [c["name"] for c in json.loads(out)["classes"]] == ["cow", "silage", "calf"]
            assert_one_error_line(*barnlab(capsys, "split", view, "--name", "t")[::2], "read-only")
        finally:  # before the view goes: sqlite keeps the view's files open while this process holds the inode
            writer.close()


def test_the_app_opens_a_read_only_project_and_refuses_edits_in_a_dialog(qtbot, project, monkeypatch):
    from PySide6.QtWidgets import QMessageBox

    from tests.support.app_gui import double_loader, make_window
    from tests.support.doubles.segmenters import DiscSegmenterDouble

    shown = []
    monkeypatch.setattr(QMessageBox, "warning",
                        lambda _parent, _title, text, *a, **k: shown.append(text) or QMessageBox.StandardButton.Ok)
    before = snapshot(project)
    with read_only(project) as view:
        window = make_window(qtbot, double_loader(DiscSegmenterDouble()))
        assert window.open_project(view) and not shown
        assert "read-only" in window.statusBar().currentMessage()
        editor = window.editor
        editor.stroke([(20, 20), (40, 20)], erase=False)
        steps = editor.undo_stack.count()
        editor.accept()
        assert len(shown) == 1 and "the project is read-only" in shown[0]
        assert editor.undo_stack.count() == steps and editor.proposal is not None  # the failed accept is dropped
        window.close()
    assert snapshot(project) == before


# ----- damaged pages -------------------------------------------------------------------------------

def leaf_pages(path: Path, table: str) -> list[int]:
    """Page numbers of the leaves of ``table``'s b-tree, read from its root page (an interior page)."""
    db = sqlite3.connect(path)
    root = db.execute("SELECT rootpage FROM sqlite_master WHERE name = ?", (table,)).fetchone()[0]
    db.close()
    data = path.read_bytes()[(root - 1) * PAGE:root * PAGE]
    assert data[0] == 0x05, "the table must span several pages"
    cells = int.from_bytes(data[3:5], "big")
    pointers = [int.from_bytes(data[12 + 2 * i:14 + 2 * i], "big") for i in range(cells)]
    return [int.from_bytes(data[p:p + 4], "big") for p in pointers] + [int.from_bytes(data[8:12], "big")]


def damage(path: Path, page: int) -> None:
    with open(path, "r+b") as handle:
        handle.seek((page - 1) * PAGE + 100)
        handle.write(b"\xff" * 2000)


def test_damaged_pages_give_a_clear_error_and_check_recovers_the_rest(project, tmp_path, capsys):
    with Project.open(project) as opened:
        originals = {a.id: a for a in opened.annotations()}
    damage(project / DB, leaf_pages(project / DB, "annotations")[-1])  # the newest annotations
    damaged = (project / DB).read_bytes()
    for command in (["info"], ["export", tmp_path / "out", "--format", "coco"], ["splits", "--show", "s"]):
        rc, _, err = barnlab(capsys, command[0], project, *command[1:])
        assert_one_error_line(rc, err, "the project database is damaged", f"run `barnlab check {project}`")

    rc, out, err = barnlab(capsys, "check", project, "--json")
    report = json.loads(out)
    assert rc == 1 and not report["healthy"]
    assert any(p.startswith("integrity: ") for p in report["problems"])
    readable = report["tables"]["annotations"]["readable"]
    assert 0 < readable < len(originals) and not report["tables"]["annotations"]["complete"]
    assert report["tables"]["frames"] == {"readable": 24, "complete": True}

    rc, out, _ = barnlab(capsys, "check", project, "--recover", tmp_path / "recovered")
    assert rc == 1 and f"annotations {readable}/{readable}" in out
    assert (project / DB).read_bytes() == damaged  # the check never writes
    assert barnlab(capsys, "check", tmp_path / "recovered")[0] == 0
    with Project.open(tmp_path / "recovered") as recovered:
        assert recovered.integrity_check() == "ok"
        kept = recovered.annotations()
        assert len(kept) == readable and recovered.split_roles("s")
        for annotation in kept:
            assert annotation == originals[annotation.id]
        run = recovered.run("a")
        assert run.load(3).color.shape == (96, 128, 3)  # frames are found in the damaged project's folder
        added = recovered.add_annotation("a", 0, "cow", np.eye(96, 128, dtype=bool), "manual")
        assert added.id == max(originals) + 1  # no id of a lost annotation is handed out again


def test_check_finds_masks_that_are_not_valid(project, tmp_path, capsys):
    """A compressed RLE of garbage (area 30.8 M px on a 96x128 frame) is found from its area; uncompressed
    counts that do not add up to the frame only by decoding (--masks, and always by --recover)."""
    assert barnlab(capsys, "check", project, "--masks")[0] == 0
    db = sqlite3.connect(project / DB)
    bad = []
    for counts in ("!!!!garbage~~~~", [10, 20]):
        rle = {"size": [96, 128], "counts": counts}
        bad.append(db.execute("INSERT INTO annotations (frame_id, class_id, rle, area, source, created, updated)"
                              " VALUES (1, 1, ?, ?, 'imported', 0, 0)", (json.dumps(rle), masks.area(rle))).lastrowid)
    db.commit()
    db.close()
    rc, out, _ = barnlab(capsys, "check", project, "--json")
    assert rc == 1 and json.loads(out)["bad_masks"] == bad[:1]
    rc, out, _ = barnlab(capsys, "check", project, "--json", "--masks")
    assert rc == 1 and json.loads(out)["bad_masks"] == bad
    barnlab(capsys, "check", project, "--recover", tmp_path / "recovered")
    with Project.open(tmp_path / "recovered") as recovered:
        assert not {a.id for a in recovered.annotations()} & set(bad)
        assert len(recovered.annotations()) == annotation_count(project) - 2


# ----- several writers at once ---------------------------------------------------------------------

@pytest.mark.parametrize("action, refusal", [("split", "a split named 'race' exists"),
                                             ("class", "a class named 'calf' already exists"),
                                             ("run", "a run named 'twin' already exists")])
def test_concurrent_check_then_insert_lets_exactly_one_win(project, tmp_path, action, refusal):
    for round_ in range(2):
        if round_:
            with Project.open(project) as opened:
                opened._db.execute("DELETE FROM " + {"split": "splits", "class": "classes", "run": "runs"}[action]
                                   + " WHERE name IN ('race', 'calf', 'twin')")
        results = race(project, tmp_path, action, 4)
        winners = [i for i, line in enumerate(results) if line.startswith("ok")]
        assert len(winners) == 1, results
        assert all(refusal in line for line in results if not line.startswith("ok")), results
        with Project.open(project) as opened:
            assert opened.integrity_check() == "ok"
            if action == "split":  # the stored plan is the winner's, not one that silently replaced it
                assert [s.params["seed"] for s in opened.splits() if s.name == "race"] == winners
            if action == "class":
                assert opened.class_info("calf").priority == winners[0]
            if action == "run":
                assert opened.run("twin").frames[0].color_path.name == f"x{winners[0]}.png"


def test_concurrent_labeling_loses_no_write(project, tmp_path):
    before = annotation_count(project)
    results = race(project, tmp_path, "label", 4)
    ids = [i for line in results for i in json.loads(line.removeprefix("ok "))]
    assert len(ids) == len(set(ids)) == 8
    with Project.open(project) as opened:
        assert opened.integrity_check() == "ok"
        stored = {a.id: a for a in opened.annotations()}
    assert set(ids) <= set(stored) and len(stored) == before + 8
    assert {(stored[i].run, stored[i].frame_index) for i in ids} == {(r, f + 6 * k) for r, f in
                                                                    [("a", 0), ("b", 0), ("a", 1), ("b", 1)]
                                                                    for k in range(2)}


# ----- a full disk ---------------------------------------------------------------------------------

def disk_project(disk: Path) -> Path:
    with make_project(disk / "p", {"a": 4}, size=(240, 320)) as project:  # a 300 KB embedding per frame
        save_split(project, "s", plan_split(project, SplitPlan(folds=2)))
    return disk / "p"


def test_full_disk_keeps_the_masks_when_only_the_embedding_cache_cannot_be_written(tmp_path, capsys):
    with small_disk(tmp_path) as disk:
        folder = disk_project(disk)
        before = annotation_count(folder)
        fill_disk(disk, 150_000)
        rc, out, err = barnlab(capsys, "label", folder, *LABEL[1:-1], "10,10,300,200")
        assert rc == 0 and out.startswith("saved annotation"), err
        assert err.startswith("warning: embedding cache ") and "no space left on device" in err
        rc, out, err = barnlab(capsys, "propagate", folder, "--run", "a", "--from", "0", "--to", "1", "--class",
                               "cow", "--overwrite")
        assert rc == 0 and out.startswith("propagated ") and out.split()[2] == "cow", err
        propagated = int(out.split()[1])
        assert err.startswith("warning: embedding cache ") and "000001.npz" in err
        assert not list((folder / "cache").rglob("*.npz")) and not list((folder / "cache").rglob(".*tmp*"))
        assert annotation_count(folder) == before + 1 + propagated and snapshot(folder)[0] == "ok"


@pytest.mark.parametrize("hold_open", [False, True], ids=["no-wal-yet", "wal-open-elsewhere"])
def test_full_disk_refuses_commits_with_one_line_and_rolls_back(tmp_path, capsys, hold_open):
    """With a connection held open (-wal and -shm exist), the failure comes at commit time and is rolled back."""
    with small_disk(tmp_path) as disk:
        folder = disk_project(disk)
        before = snapshot(folder)
        holder = Project.open(folder) if hold_open else None
        try:
            filler = fill_disk(disk, 0)
            for command in (LABEL, ["split", "--name", "t", "--folds", "2"], ["splits", "--delete", "s"]):
                rc, _, err = barnlab(capsys, command[0], folder, *command[1:])
                assert_one_error_line(rc, err, f"{DB}: disk full: the change was not saved; 0 B free of ",
                                      f" at {folder}")
        finally:
            if holder is not None:
                holder.close()
        filler.unlink()
        assert snapshot(folder) == before and before[0] == "ok"
