"""The store's SQL written once behaves alike on both backends; PostgreSQL's own cases (a connection lost inside
a transaction, two clients upgrading one shared project at once)."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import psycopg
import pytest

from labeling import project_schema as schema
from labeling.errors import InputError
from labeling.project import Project
from labeling.run import FrameRef, Intrinsics, Run

STAMPS = [1.7e9 + i / 15 for i in range(6)]  # needs 8-byte floats: PostgreSQL's REAL would round them to 128 s


def make(location, frames: Path) -> Project:
    project = Project.create(location, frames_root=frames)
    refs = [FrameRef(i, t, frames / f"{i:06d}.png", None, t) for i, t in enumerate(STAMPS)]
    project.add_run(Run("run", Intrinsics(64, 48, 50, 50, 32, 24), 1000.0, refs))
    return project


def test_dialect_statements_behave_alike(store_location, tmp_path) -> None:
    with make(store_location(), tmp_path) as project:
        assert [f.timestamp for f in project.run("run").frames] == STAMPS
        with project._transaction() as db:
            db.execute("INSERT OR IGNORE INTO classes (name, color, priority) VALUES (?, ?, ?)", ("cow", "#000000", 9))
            db.execute("INSERT OR IGNORE INTO classes (name, color, priority) VALUES (?, ?, ?)", ("calf", "#111111", 3))
        assert [(c.name, c.priority) for c in project.classes()] == [("cow", 2), ("silage", 1), ("calf", 3)]
        like = project._db.execute("SELECT COUNT(*) FROM frames WHERE color_path LIKE '%' || ? || '%'", ("0003",))
        assert like.fetchone()[0] == 1  # a literal % in the statement itself


def test_lost_connection_inside_a_transaction_rolls_back(postgres_server, postgres_url, tmp_path) -> None:
    with make(postgres_url, tmp_path) as project:
        mask = np.zeros((48, 64), bool)
        mask[4:9, 4:9] = True
        rle = project.add_annotation("run", 0, "cow", mask, "manual").rle
        with pytest.raises(InputError, match=r"/test_\d+_\d+: lost the connection to the server .*rolled back"):
            with project._transaction() as db:
                db.execute("DELETE FROM annotations")
                pid = db.execute("SELECT pg_backend_pid()").fetchone()[0]
                with psycopg.connect(postgres_server.url("postgres"), autocommit=True) as admin:
                    admin.execute("SELECT pg_terminate_backend(%s)", (pid,))
                db.execute("UPDATE frames SET status = 'done'")
        assert [a.rle for a in project.annotations()] == [rle]
        assert set(project.frame_statuses("run").values()) == {"todo"}


def test_two_clients_upgrading_one_shared_project_at_once(postgres_url, tmp_path, monkeypatch) -> None:
    make(postgres_url, tmp_path).close()
    migration = "ALTER TABLE runs ADD COLUMN notes TEXT NOT NULL DEFAULT ''"
    monkeypatch.setattr(schema, "MIGRATIONS", (*schema.MIGRATIONS, migration))
    monkeypatch.setattr(schema, "SCHEMA_VERSION", len(schema.MIGRATIONS))
    results, go = [], threading.Barrier(3)

    def client() -> None:
        go.wait()
        try:
            with Project.open(postgres_url) as project:
                results.append(project._db.schema_version())
        except Exception as exc:  # noqa: BLE001 (reported by the assertion below)
            results.append(exc)

    threads = [threading.Thread(target=client) for _ in range(3)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(60)
    assert results == [schema.SCHEMA_VERSION] * 3
    with Project.open(postgres_url) as project:
        assert project._db.execute("SELECT notes FROM runs").fetchall() == [("",)]


def test_after_a_server_restart_one_call_fails_and_the_next_reconnects(postgres_server, postgres_url,
                                                                       tmp_path) -> None:
    with make(postgres_url, tmp_path) as project:
        threads = [threading.Thread(target=lambda: [project.runs() for _ in range(20)]) for _ in range(4)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(60)
        assert project._db.pool.get_stats()["pool_size"] > 1  # several pooled connections, all stale below
        postgres_server.stop("fast")
        postgres_server.start()
        with pytest.raises(InputError, match=r"/test_\d+_\d+: lost the connection to the server"):
            project.set_frame_status("run", 2, "done")
        project.set_frame_status("run", 2, "done")
        assert project.frame_statuses("run")[2] == "done"
