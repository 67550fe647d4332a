"""Shared projects on a real PostgreSQL server, through the `barnlab` command line.

`new` and `share` make them, every PROJECT verb reads them as it reads a folder
(a COCO export of a shared project equals one of the same project kept local),
and the server's failures are one line naming host:port/db, never a password.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import psycopg
import pytest

from app.cli import main
from labeling.project import Project
from labeling.project_location import FRAMES_ROOT_ENV, public_url
from labeling.splits import SplitPlan, plan_split, save_split
from tests.support.labeled_project import make_project
from tests.support.postgres_server import free_port


def barnlab(capsys, *args) -> tuple[int, str, str]:
    capsys.readouterr()
    rc = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return rc, out, err


def one_error_line(rc: int, err: str) -> str:
    assert rc != 0 and err.count("barnlab: error: ") == 1 and "Traceback" not in err, err
    line = err[err.index("barnlab: error: "):]
    assert line.endswith("\n") and "\n" not in line[:-1], err
    return line


@pytest.fixture
def local(tmp_path) -> Path:
    """A labeled local project (two runs of PNG frames) with one stored split."""
    folder = tmp_path / "local"
    with make_project(folder, {"a": 9, "b": 7}, size=(48, 64)) as project:
        save_split(project, "s", plan_split(project, SplitPlan(folds=3)))
    return folder


@pytest.fixture
def shared_env(tmp_path, monkeypatch):
    monkeypatch.setenv("BARNLAB_SHARED_CACHE", str(tmp_path / "shared-cache"))


def test_share_copies_counts_and_exports_equal_a_local_copy(capsys, local, postgres_url, tmp_path, monkeypatch,
                                                            shared_env) -> None:
    rc, out, err = barnlab(capsys, "share", local, postgres_url)
    assert rc == 0, err
    with Project.open(local) as project:
        annotations = len(project.annotations())
        frames = sum(r.frame_count for r in project.runs())
    assert f"frames {frames}," in out and f"annotations {annotations}," in out and "counts verified" in out
    assert f"{frames} frame paths are relative to the frames root" in out

    monkeypatch.setenv(FRAMES_ROOT_ENV, str(local))  # this client mounts the shared frames where they lie
    rc, shared_info, err = barnlab(capsys, "info", postgres_url, "--json")
    assert rc == 0, err
    rc, local_info, err = barnlab(capsys, "info", local, "--json")
    shared_info, local_info = json.loads(shared_info), json.loads(local_info)
    assert shared_info.pop("project") == postgres_url and local_info.pop("project") == str(local)
    assert shared_info == local_info and shared_info["splits"] == ["s"]

    rc, _, err = barnlab(capsys, "export", postgres_url, tmp_path / "shared-out", "--format", "coco", "--split", "s")
    assert rc == 0, err
    rc, _, err = barnlab(capsys, "export", local, tmp_path / "local-out", "--format", "coco", "--split", "s")
    assert rc == 0, err
    files = sorted(p.relative_to(tmp_path / "local-out") for p in (tmp_path / "local-out").rglob("*.json"))
    assert len(files) > 3
    for name in files:
        if name.name != "manifest.json":  # the manifest names the project it came from
            assert (tmp_path / "shared-out" / name).read_bytes() == (tmp_path / "local-out" / name).read_bytes(), name

    # labeling the shared project goes on with the next ids, never reusing a copied one
    with Project.open(postgres_url) as project:
        new = project.add_annotation("a", 0, "cow", project.annotations("a", 0)[0].rle, "manual")
    assert new.id == annotations + 1


def test_new_and_share_refuse_a_database_that_is_not_empty(capsys, local, postgres_url, shared_env) -> None:
    rc, out, err = barnlab(capsys, "new", postgres_url)
    assert rc == 0 and out.strip() == f"created project {postgres_url}", err
    for command in (("new", postgres_url), ("share", local, postgres_url)):
        line = one_error_line(*barnlab(capsys, *command)[::2])
        assert "is not empty (tables: " in line and "/test_" in line, line
    with Project.open(postgres_url) as project:
        assert project.runs() == [] and [c.name for c in project.classes()] == ["cow", "silage"]


def test_check_says_it_reads_local_projects_only(capsys, postgres_url) -> None:
    line = one_error_line(*barnlab(capsys, "check", postgres_url)[::2])
    assert "reads local project files (SQLite) only" in line


def test_missing_frames_root_is_one_message(capsys, local, postgres_url, tmp_path, monkeypatch, shared_env) -> None:
    assert barnlab(capsys, "share", local, postgres_url)[0] == 0
    monkeypatch.delenv(FRAMES_ROOT_ENV, raising=False)
    line = one_error_line(*barnlab(capsys, "export", postgres_url, tmp_path / "out", "--format", "coco")[::2])
    assert f"no frames root for the shared project: set {FRAMES_ROOT_ENV}" in line
    monkeypatch.setenv(FRAMES_ROOT_ENV, str(tmp_path / "not-mounted"))
    line = one_error_line(*barnlab(capsys, "export", postgres_url, tmp_path / "out", "--format", "coco")[::2])
    assert "not-mounted: the frames root of 127.0.0.1:" in line and "is not mounted here" in line
    assert not (tmp_path / "out").exists()


def server_errors(postgres_server, postgres_url) -> dict[str, tuple[str, str]]:
    """URL (and PGPASSWORD) -> the phrase its one-line error must hold."""
    host = f"{postgres_server.host}:{postgres_server.port}"
    return {
        "refused": (f"postgresql://barnlab_test@127.0.0.1:{free_port()}/x", "the server refused the connection"),
        "password": (postgres_url.replace("barnlab_test@", "barnlab_test:wrong-secret@"),
                     "wrong password for user barnlab_test (barnlab reads it from PGPASSWORD, ~/.pgpass"),
        "database": (postgres_server.url("no_such_db"), f"{host}/no_such_db: no database no_such_db on the server"),
        "sslmode": (postgres_url + "?sslmode=require", "server does not support SSL, but SSL was required"),
    }


@pytest.mark.parametrize("case", ["refused", "password", "database", "sslmode"])
def test_connection_failures_are_one_line_naming_the_server(capsys, postgres_server, postgres_url, case) -> None:
    url, phrase = server_errors(postgres_server, postgres_url)[case]
    line = one_error_line(*barnlab(capsys, "info", url)[::2])
    assert phrase in line and "wrong-secret" not in line, line
    assert line.startswith("barnlab: error: 127.0.0.1:"), line


def test_lost_connection_and_refused_permission_roll_back(postgres_server, postgres_url, tmp_path, monkeypatch,
                                                          shared_env) -> None:
    from labeling.errors import InputError

    monkeypatch.setenv(FRAMES_ROOT_ENV, str(tmp_path))
    make_project(tmp_path / "local", {"a": 3}).close()
    dbname = postgres_url.rsplit("/", 1)[1]
    main(["share", str(tmp_path / "local"), postgres_url])
    with Project.open(postgres_url) as project:
        count = len(project.annotations())
        with psycopg.connect(postgres_server.url("postgres"), autocommit=True) as admin:
            admin.execute("SELECT pg_terminate_backend(pid) FROM pg_stat_activity WHERE datname = %s "
                          "AND application_name = 'barnlab'", (dbname,))
        with pytest.raises(InputError, match=r"^127\.0\.0\.1:\d+/test_\d+_\d+: lost the connection to the server"
                                             r" .*an unfinished change was rolled back, nothing was changed"):
            project.add_annotation("a", 1, "cow", project.annotations("a", 0)[0].rle, "manual")
        assert len(project.annotations()) == count  # the pool replaced the lost connections

    with psycopg.connect(postgres_url, autocommit=True) as admin:
        admin.execute("CREATE ROLE reader LOGIN PASSWORD 'r'; GRANT SELECT ON ALL TABLES IN SCHEMA public TO reader")
    monkeypatch.setenv("PGPASSWORD", "r")
    with Project.open(postgres_server.url(dbname, user="reader")) as project:
        # the save's first write is the frame's version count (labeling.project_team)
        with pytest.raises(InputError, match=r"/test_\d+_\d+: permission denied \(for table frames\): your "
                                             "role may not do this; nothing was changed"):
            project.add_annotation("a", 1, "cow", project.annotations("a", 0)[0].rle, "manual")
        assert len(project.annotations()) == count


def test_public_url_strips_the_password() -> None:
    assert public_url("postgresql://ann:s3cret@db.barn:5433/herd?sslmode=require") == \
        "postgresql://ann@db.barn:5433/herd?sslmode=require"
    assert public_url("postgresql://db.barn/herd?password=s3cret&sslmode=verify-full") == \
        "postgresql://db.barn/herd?sslmode=verify-full"
    assert public_url("postgresql://db.barn/herd?sslmode=require&password=s3cret") == \
        "postgresql://db.barn/herd?sslmode=require"


def test_server_init_roles_annotator_labels_but_cannot_delete_a_run(capsys, postgres_server, postgres_url, tmp_path,
                                                                     monkeypatch, shared_env) -> None:
    monkeypatch.setenv(FRAMES_ROOT_ENV, str(tmp_path))
    rc, out, err = barnlab(capsys, "server", "init", postgres_url)
    assert rc == 0 and "GRANT INSERT, UPDATE, DELETE ON annotations TO barnlab_annotator" in out, err
    assert barnlab(capsys, "server", "init", postgres_url)[0] == 0  # again: nothing to create, grants renewed
    dbname = postgres_url.rsplit("/", 1)[1]
    with Project.open(postgres_url) as project:
        project.add_run(make_project(tmp_path / "local", {"a": 3}).run("a"))
    with psycopg.connect(postgres_url, autocommit=True) as admin:
        admin.execute("DO $$ BEGIN IF NOT EXISTS (SELECT FROM pg_roles WHERE rolname = 'ann') THEN"
                      " CREATE ROLE ann LOGIN PASSWORD 'a' IN ROLE barnlab_annotator;"
                      " CREATE ROLE boss LOGIN PASSWORD 'a' IN ROLE barnlab_manager; END IF; END $$")
        admin.execute(f"GRANT CONNECT ON DATABASE {dbname} TO barnlab_annotator, barnlab_manager")
    monkeypatch.setenv("PGPASSWORD", "a")
    annotator = postgres_server.url(dbname, user="ann")
    with Project.open(annotator) as project:
        mask = np.zeros((48, 64), bool)
        mask[5:20, 5:30] = True
        added = project.add_annotation("a", 1, "cow", mask, "manual")
        project.set_frame_status("a", 1, "done")
    line = one_error_line(*barnlab(capsys, "delete-run", annotator, "a")[::2])
    assert f"/{dbname}: permission denied (for table runs): your role may not do this; nothing was changed" in line
    with Project.open(annotator) as project:
        assert [r.name for r in project.runs()] == ["a"] and project.annotation(added.id).area == 15 * 25
    rc, out, err = barnlab(capsys, "delete-run", postgres_server.url(dbname, user="boss"), "a")
    assert rc == 0, err
    with Project.open(annotator) as project:
        assert project.runs() == [] and project.annotations() == []


def test_import_into_a_shared_project_writes_under_the_frames_root(capsys, postgres_url, tmp_path, monkeypatch,
                                                                   shared_env) -> None:
    import cv2

    root = tmp_path / "mnt" / "barn-frames"
    root.mkdir(parents=True)
    monkeypatch.setenv(FRAMES_ROOT_ENV, str(root))
    video = tmp_path / "walk.mp4"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (64, 48))
    for i in range(6):
        writer.write(np.full((48, 64, 3), 40 * i, np.uint8))
    writer.release()
    assert barnlab(capsys, "new", postgres_url)[0] == 0
    rc, _, err = barnlab(capsys, "import", postgres_url, video)
    assert rc == 0, err
    with psycopg.connect(postgres_url) as db:
        stored = [row[0] for row in db.execute("SELECT color_path FROM frames ORDER BY idx")]
    assert len(stored) == 6 and all(p.startswith("runs/walk/color/") for p in stored)  # relative to the root
    with Project.open(postgres_url) as project:
        frame = project.run("walk").load(3)
        assert project.run("walk").frames[3].color_path.is_relative_to(root) and abs(frame.color.mean() - 120) < 8
