"""Project store robustness on both backends (SQLite, PostgreSQL): SIGKILL mid-write, two writing processes,
stable ids, schema migration; SQLite's file-level checks (WAL replay, the rebuilt table) on SQLite alone."""

from __future__ import annotations

import json
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from labeling import project as store
from labeling import project_schema as schema
from labeling.errors import BarnlabError, InputError
from labeling.mask_check import frame_mask
from labeling.project import Project
from labeling.run import FrameRef, Intrinsics, Run
from tests.support.store_backends import raw_rows, set_schema_version

FRAMES = 20
# Writes annotations one by one (one transaction each) and prints each id once add_annotation returned.
WRITER = """
import sys, time
from pathlib import Path
import numpy as np
from labeling.project import Project

folder, first, count, go = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), Path(sys.argv[4])
project = Project.open(folder)
print("ready", flush=True)
while not go.exists():
    time.sleep(0.005)
y, x = np.mgrid[0:480, 0:640]
for i in range(first, first + count):
    mask = (x - 320 - i % 200) ** 2 / 150 ** 2 + (y - 240) ** 2 / 90 ** 2 < 1
    a = project.add_annotation("run", i % 20, "cow", mask, "manual", {"points": [[i, 240]]})
    print(a.id, flush=True)
    project.annotations("run", i % 20)
print("done", flush=True)
"""


def make_project(location: str | Path, frames: Path | None = None) -> str | Path:
    """A project at ``location`` with one run of FRAMES frames (paths in ``frames``, else the project folder)."""
    frames = frames or Path(location)
    refs = [FrameRef(i, 100.0 + i / 30, frames / f"c{i}.png", frames / f"d{i}.png", 100.0 + i / 30)
            for i in range(FRAMES)]
    with Project.create(location) as project:
        project.add_run(Run("run", Intrinsics(640, 480, 525, 525, 319.5, 239.5), 1000.0, refs))
    return location


def new_project(store_location, tmp_path: Path) -> str | Path:
    return make_project(store_location(), tmp_path)


def writer(folder: str | Path, first: int, count: int, go: Path) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(folder), str(first), str(count), str(go)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready", proc.stderr.read()
    return proc


def expected_mask(i: int) -> np.ndarray:
    y, x = np.mgrid[0:480, 0:640]
    return (x - 320 - i % 200) ** 2 / 150 ** 2 + (y - 240) ** 2 / 90 ** 2 < 1


@pytest.mark.parametrize("kill_after", [7, 23])
def test_sigkill_mid_stream_loses_no_reported_annotation(store_location, tmp_path: Path, kill_after: int) -> None:
    folder = new_project(store_location, tmp_path)
    go = tmp_path / "go"
    go.touch()
    proc = writer(folder, 0, 100_000, go)
    reported = [int(proc.stdout.readline()) for _ in range(kill_after)]
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    reported += [int(line) for line in proc.stdout.read().split() if line.isdigit()]
    assert proc.returncode == -signal.SIGKILL
    if isinstance(folder, Path):
        assert (folder / "barnlab.sqlite-wal").exists(), "killed before checkpointing: the WAL must be replayed"

    with Project.open(folder) as project:
        assert project.integrity_check() == "ok"
        stored = {a.id: a for a in project.annotations("run")}
    assert set(reported) <= set(stored)
    assert len(stored) - len(reported) <= 1  # at most the one committed while its id was being printed
    for i, aid in enumerate(reported):
        np.testing.assert_array_equal(stored[aid].mask(), expected_mask(i))
        assert stored[aid].prompts == {"points": [[i, 240]]}


def test_two_processes_write_one_project(store_location, tmp_path: Path) -> None:
    folder = new_project(store_location, tmp_path)
    go = tmp_path / "go"
    procs = [writer(folder, 0, 60, go), writer(folder, 1000, 60, go)]
    go.touch()
    outputs = [p.communicate(timeout=120) for p in procs]
    for proc, (out, err) in zip(procs, outputs):
        assert proc.returncode == 0, err
        assert out.split()[-1] == "done"
    ids = [[int(v) for v in out.split()[:-1]] for out, _ in outputs]
    with Project.open(folder) as project:
        assert project.integrity_check() == "ok"
        stored = {a.id: a for a in project.annotations("run")}
    assert len(stored) == 120 and set(ids[0]) | set(ids[1]) == set(stored)
    assert set(ids[0]).isdisjoint(ids[1])
    # the two streams interleaved rather than running one after the other
    assert min(ids[1]) < max(ids[0]) and min(ids[0]) < max(ids[1])
    for first, stream in ((0, ids[0]), (1000, ids[1])):
        for i, aid in zip(range(first, first + 60), stream):
            assert stored[aid].prompts == {"points": [[i, 240]]}


def test_migration_from_older_schema(store_location, tmp_path: Path, monkeypatch) -> None:
    folder = new_project(store_location, tmp_path)
    with Project.open(folder) as project:
        project.add_annotation("run", 3, "silage", np.eye(480, 640, dtype=bool), "manual")
    migration = ("ALTER TABLE runs ADD COLUMN notes TEXT NOT NULL DEFAULT '';"
                 " CREATE INDEX frames_time ON frames(timestamp)")
    monkeypatch.setattr(schema, "MIGRATIONS", (*schema.MIGRATIONS, migration))
    monkeypatch.setattr(schema, "SCHEMA_VERSION", len(schema.MIGRATIONS))

    with Project.open(folder) as project:
        assert project._db.schema_version() == schema.SCHEMA_VERSION
        assert project._db.execute("SELECT notes FROM runs").fetchall() == [("",)]
        [annotation] = project.annotations("run", 3)
        assert annotation.area == 480 and annotation.class_name == "silage"
        assert project.integrity_check() == "ok"
    indexes = ("SELECT indexname FROM pg_indexes WHERE indexname = 'frames_time'" if isinstance(folder, str)
               else "SELECT name FROM sqlite_master WHERE name = 'frames_time'")
    assert raw_rows(folder, indexes) == [("frames_time",)]


def test_failed_migration_keeps_old_version(store_location, tmp_path: Path, monkeypatch) -> None:
    folder = new_project(store_location, tmp_path)
    monkeypatch.setattr(schema, "MIGRATIONS", (*schema.MIGRATIONS, "ALTER TABLE runs ADD COLUMN x INT; SELECT nope"))
    monkeypatch.setattr(schema, "SCHEMA_VERSION", len(schema.MIGRATIONS))
    with pytest.raises(InputError, match="cannot migrate schema .* the (file|database) is unchanged"):
        Project.open(folder)
    monkeypatch.undo()
    with Project.open(folder) as project:
        assert project._db.schema_version() == len(schema.MIGRATIONS)
        with pytest.raises(project._db.Error):
            project._db.execute("SELECT x FROM runs")


def make_v2_project(folder: str | Path, monkeypatch, frames: Path | None = None) -> list[int]:
    """A project at schema 2 (plain INTEGER PRIMARY KEY ids) with the rows that store wrote; one deleted."""
    with monkeypatch.context() as patch:
        patch.setattr(schema, "MIGRATIONS", schema.MIGRATIONS[:2])
        patch.setattr(schema, "SCHEMA_VERSION", 2)
        with Project.open(make_project(folder, frames)) as project:
            ids = []
            for i in range(8):  # as that store inserted them (today's store writes columns schema 2 lacks)
                rle, area = frame_mask(expected_mask(i), "run", i % 5, (480, 640))
                ids.append(project._db.insert(
                    "INSERT INTO annotations (frame_id, class_id, rle, area, source, prompts, created, updated)"
                    " VALUES ((SELECT id FROM frames WHERE idx = ?), ?, ?, ?, ?, ?, ?, ?)",
                    (i % 5, 1 + i % 2, json.dumps(rle), area, store.SOURCES[i % 4],
                     json.dumps({"points": [[i, 240]], "note": "kuh ü"}), 100.0 + i, 100.0 + i)))
            project._db.execute("DELETE FROM annotations WHERE id = ?", (ids[3],))
    return [i for i in ids if i != ids[3]]


def snapshot(folder: Path) -> dict:
    """Schema version, annotation rows, the annotations table's indexes and foreign keys, and the whole dump."""
    db = sqlite3.connect(folder / "barnlab.sqlite")
    state = {"version": db.execute("PRAGMA user_version").fetchone()[0],
             "rows": db.execute("SELECT * FROM annotations ORDER BY id").fetchall(),
             "indexes": db.execute("SELECT name, sql FROM sqlite_master WHERE type = 'index'"
                                   " AND tbl_name = 'annotations' ORDER BY name").fetchall(),
             "foreign_keys": db.execute("PRAGMA foreign_key_list(annotations)").fetchall(),
             "table": db.execute("SELECT sql FROM sqlite_master WHERE name = 'annotations'").fetchone()[0],
             "dump": list(db.iterdump())}
    db.close()
    return state


def test_deleted_annotation_ids_are_never_reused(store_location, tmp_path: Path) -> None:
    folder = new_project(store_location, tmp_path)
    with Project.open(folder) as project:
        first = [project.add_annotation("run", i, "cow", expected_mask(i), "manual") for i in range(3)]
        project.delete_annotation(first[-1].id)
        later = project.add_annotation("run", 3, "cow", expected_mask(3), "manual")
        assert later.id == first[-1].id + 1  # a plain INTEGER PRIMARY KEY hands out max(id) + 1 again
        project.restore_annotation(first[-1])  # undo of the delete: its id is still free
        removed, added = project.replace_annotations("run", 3, ["cow"], ["manual"],
                                                     [("cow", expected_mask(4), "propagated", {})])
        assert [a.id for a in removed] == [later.id] and added[0].id == later.id + 1
    with Project.open(folder) as project:
        project.delete_annotation(added[0].id)
    with Project.open(folder) as project:
        reopened = project.add_annotation("run", 5, "silage", expected_mask(5), "manual")
        assert reopened.id == added[0].id + 1
        assert [a.id for a in project.annotations("run")] == [a.id for a in first] + [reopened.id]
        assert project._db.schema_version() == schema.SCHEMA_VERSION


def test_v2_project_migrates_to_stable_ids(tmp_path: Path, monkeypatch) -> None:
    folder = tmp_path / "project"
    ids = make_v2_project(folder, monkeypatch)
    before = snapshot(folder)
    assert before["version"] == 2 and "AUTOINCREMENT" not in before["table"]
    assert [row[0] for row in before["rows"]] == ids

    with Project.open(folder) as project:
        assert project.integrity_check() == "ok"
        assert project._db.execute("PRAGMA foreign_key_check").fetchall() == []
        assert project._db.execute("SELECT seq FROM sqlite_sequence WHERE name = 'annotations'").fetchone() == (
            max(ids),)
        stored = {a.id: a for a in project.annotations("run")}
    after = snapshot(folder)
    assert after["version"] == 4 and "AUTOINCREMENT" in after["table"]
    # same ids, same bytes in every column; schema 4 adds the author, unknown for these
    assert [row[:-1] for row in after["rows"]] == before["rows"] and {row[-1] for row in after["rows"]} == {""}
    assert after["indexes"][1:] == before["indexes"] and after["indexes"][0][0] == "annotations_author"
    assert after["foreign_keys"] == before["foreign_keys"] and len(after["foreign_keys"]) == 2
    for i, aid in zip([0, 1, 2, 4, 5, 6, 7], ids):
        np.testing.assert_array_equal(stored[aid].mask(), expected_mask(i))
    assert snapshot(make_project(tmp_path / "new"))["table"] == after["table"]  # new projects: the same table

    with Project.open(folder) as project:
        project.delete_annotation(max(ids))
        assert project.add_annotation("run", 0, "cow", expected_mask(9), "manual").id == max(ids) + 1


def test_failed_v3_migration_leaves_v2_file_unchanged(tmp_path: Path, monkeypatch) -> None:
    folder = tmp_path / "project"
    make_v2_project(folder, monkeypatch)
    before = snapshot(folder)
    # the real rebuild runs (new table, copy, drop, rename, indexes), then a statement fails
    monkeypatch.setattr(schema, "MIGRATIONS", (*schema.MIGRATIONS[:2], schema.MIGRATIONS[2] + "; SELECT nope"))
    with pytest.raises(InputError, match="cannot migrate schema 2 to 3 .* the file is unchanged"):
        Project.open(folder)
    assert snapshot(folder) == before


def test_v2_project_keeps_its_rows_and_ids_on_either_backend(store_location, tmp_path: Path, monkeypatch) -> None:
    folder = store_location()
    ids = make_v2_project(folder, monkeypatch, tmp_path)
    before = raw_rows(folder, "SELECT * FROM annotations ORDER BY id")
    with Project.open(folder) as project:
        assert project._db.schema_version() == schema.SCHEMA_VERSION
        assert sorted(a.id for a in project.annotations("run")) == ids
        project.delete_annotation(max(ids))
        assert project.add_annotation("run", 0, "cow", expected_mask(9), "manual").id == max(ids) + 1
    after = raw_rows(folder, "SELECT * FROM annotations ORDER BY id")
    columns = len(before[0])  # schema 4 adds the author after them
    assert [row[:columns] for row in after[:-1]] == before[:-1]  # same ids and bytes
    assert after[-1][0] == max(ids) + 1  # the deleted id not reused


def test_newer_schema_is_refused(store_location, tmp_path: Path) -> None:
    folder = new_project(store_location, tmp_path)
    set_schema_version(folder, schema.SCHEMA_VERSION + 1)
    with pytest.raises(InputError, match="written by a newer barnlab"):
        Project.open(folder)


def test_not_a_project(tmp_path: Path) -> None:
    (tmp_path / "barnlab.sqlite").write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(InputError, match=r"is not a barnlab database \(not an SQLite file\)"):
        Project.open(tmp_path)


def test_empty_database_is_not_a_project(postgres_url) -> None:
    with pytest.raises(InputError, match=r"/test_\d+_\d+: holds no barnlab project \(no tables\); `barnlab new URL`"):
        Project.open(postgres_url)


def test_renaming_a_class_to_a_taken_name_is_refused(store_location, tmp_path: Path) -> None:
    with Project.open(new_project(store_location, tmp_path)) as project:
        with pytest.raises(BarnlabError, match="a class named 'cow' already exists"):
            project.update_class("silage", new_name="cow", color="#000000")
        assert [(c.name, c.color) for c in project.classes()] == [("cow", "#e6194b"), ("silage", "#3cb44b")]
        assert project.update_class("silage", new_name="silage", priority=5).priority == 5  # its own name is fine
