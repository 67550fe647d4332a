"""Project -> Open shared project (pytest-qt): a demo project shared on a real PostgreSQL server, opened through
the dialog, labeled in the window; the recent list and the title never show the password; a dropped connection
loses no proposal."""

from __future__ import annotations

from pathlib import Path

import pytest
from PySide6.QtCore import Qt, QTimer
from PySide6.QtWidgets import QApplication, QMessageBox

from app.cli import main
from app.project_controller import RECENT_KEY
from app.shared_project_dialog import SharedProjectDialog
from labeling.project import Project
from labeling.project_location import FRAMES_ROOT_ENV
from tests.support.app_gui import isolated_settings  # noqa: F401 (autouse fixture)
from tests.support.app_gui import click, double_loader, key, make_window
from tests.support.demo_subset import demo_subset_template, fresh_copy
from tests.support.doubles.segmenters import DiscSegmenterDouble
from tests.support.postgres_server import PASSWORD


@pytest.fixture(scope="module")
def demo_template(tmp_path_factory) -> Path:
    return demo_subset_template(tmp_path_factory.mktemp("demo") / "project", [0, 8, 16])


def fill_dialog(qtbot, url: str, frames_root: str, shots: Path | None) -> None:
    """Fill the open Open-shared-project dialog (once it shows) and press Open."""
    def fill() -> None:
        dialog = QApplication.activeModalWidget()
        if not isinstance(dialog, SharedProjectDialog):
            QTimer.singleShot(20, fill)
            return
        dialog.url.setText(url)
        dialog.frames_root.setText(frames_root)
        if shots:
            dialog.grab().save(str(shots / "shared_project_dialog.png"))
        dialog.accept()
    QTimer.singleShot(0, fill)


def test_open_shared_project_label_and_remember_without_password(qtbot, demo_template, tmp_path, postgres_url,
                                                                 monkeypatch, artifacts):
    demo = fresh_copy(demo_template, tmp_path)
    monkeypatch.setenv("BARNLAB_SHARED_CACHE", str(tmp_path / "shared-cache"))
    monkeypatch.delenv(FRAMES_ROOT_ENV, raising=False)
    assert main(["share", str(demo), postgres_url]) == 0
    with_password = postgres_url.replace("barnlab_test@", f"barnlab_test:{PASSWORD}@")

    window = make_window(qtbot, double_loader(DiscSegmenterDouble()))
    fill_dialog(qtbot, with_password, str(demo), artifacts)
    window.actions_by_name["project.open_shared"].trigger()
    editor = window.editor
    qtbot.waitUntil(lambda: editor.project is not None and editor.run is not None, timeout=20000)
    assert editor.project.shared and editor.run.name == "demo"
    assert PASSWORD not in window.windowTitle() and postgres_url in window.windowTitle()
    recent = window.settings.value(RECENT_KEY)
    assert recent[0] == postgres_url and not any(PASSWORD in item for item in recent)

    window.activateWindow()  # back from the dialog: the window's shortcuts need it active
    qtbot.waitUntil(window.isActiveWindow)
    key(qtbot, window, Qt.Key.Key_1)
    click(qtbot, window, 60, 60)
    qtbot.waitUntil(lambda: editor.proposal is not None, timeout=20000)
    with Project.open(postgres_url, frames_root=demo) as project:
        before = len(project.annotations("demo", 0))
    key(qtbot, window, Qt.Key.Key_Return)
    with Project.open(postgres_url, frames_root=demo) as project:
        assert len(project.annotations("demo", 0)) == before + 1
        assert project.annotations("demo", 0)[-1].source == "prompt"
    window.grab().save(str(artifacts / "shared_project_window.png"))

    # the recent entry opens again with the frames root remembered for the server
    window.editor.set_project(None)
    monkeypatch.delenv(FRAMES_ROOT_ENV, raising=False)
    assert window.open_project(recent[0]) and window.editor.project.folder == demo


def test_without_the_frames_mount_the_window_says_so_once(qtbot, demo_template, tmp_path, postgres_url, monkeypatch):
    demo = fresh_copy(demo_template, tmp_path)
    monkeypatch.setenv("BARNLAB_SHARED_CACHE", str(tmp_path / "shared-cache"))
    assert main(["share", str(demo), postgres_url]) == 0
    monkeypatch.setenv(FRAMES_ROOT_ENV, str(tmp_path / "not-mounted"))
    shown = []
    monkeypatch.setattr(QMessageBox, "warning", lambda _parent, _title, text, *a: shown.append(text))
    window = make_window(qtbot, double_loader(DiscSegmenterDouble()))
    assert not window.open_project(postgres_url)
    assert len(shown) == 1 and "not-mounted: the frames root of 127.0.0.1:" in shown[0], shown
    assert window.editor.project is None


def test_delete_run_in_the_window_is_refused_for_an_annotator(qtbot, demo_template, tmp_path, postgres_server,
                                                              postgres_url, monkeypatch):
    import psycopg

    demo = fresh_copy(demo_template, tmp_path)
    monkeypatch.setenv("BARNLAB_SHARED_CACHE", str(tmp_path / "shared-cache"))
    monkeypatch.setenv(FRAMES_ROOT_ENV, str(demo))
    assert main(["share", str(demo), postgres_url]) == 0
    assert main(["server", "init", postgres_url]) == 0
    dbname = postgres_url.rsplit("/", 1)[1]
    with psycopg.connect(postgres_url, autocommit=True) as admin:
        admin.execute("DO $$ BEGIN IF NOT EXISTS (SELECT FROM pg_roles WHERE rolname = 'ann_gui') THEN"
                      " CREATE ROLE ann_gui LOGIN PASSWORD 'a' IN ROLE barnlab_annotator; END IF; END $$")
        admin.execute(f"GRANT CONNECT ON DATABASE {dbname} TO barnlab_annotator")
    shown = []
    monkeypatch.setattr(QMessageBox, "warning", lambda _parent, _title, text, *a: shown.append(text))
    monkeypatch.setattr(QMessageBox, "question", lambda *_a: QMessageBox.StandardButton.Yes)
    monkeypatch.setenv("PGPASSWORD", "a")
    window = make_window(qtbot, double_loader(DiscSegmenterDouble()))
    assert window.open_project(postgres_server.url(dbname, user="ann_gui"))
    window.actions_by_name["project.delete_run"].trigger()
    assert len(shown) == 1 and "permission denied (for table runs): your role may not do this" in shown[0], shown
    assert [r.name for r in window.editor.project.runs()] == ["demo"]
    monkeypatch.delenv("PGPASSWORD")
    assert window.open_project(postgres_url)  # the owner may
    window.actions_by_name["project.delete_run"].trigger()
    assert window.editor.project.runs() == [] and len(shown) == 1


def test_a_save_when_the_server_dropped_the_connection_is_kept_and_saved_on_retry(qtbot, demo_template, tmp_path,
                                                                                 postgres_url, monkeypatch):
    import psycopg

    demo = fresh_copy(demo_template, tmp_path)
    monkeypatch.setenv("BARNLAB_SHARED_CACHE", str(tmp_path / "shared-cache"))
    monkeypatch.setenv(FRAMES_ROOT_ENV, str(demo))
    assert main(["share", str(demo), postgres_url]) == 0
    shown = []
    monkeypatch.setattr(QMessageBox, "warning", lambda _parent, _title, text, *a: shown.append(text))
    window = make_window(qtbot, double_loader(DiscSegmenterDouble()))
    assert window.open_project(postgres_url)
    editor = window.editor
    key(qtbot, window, Qt.Key.Key_1)
    click(qtbot, window, 60, 60)
    qtbot.waitUntil(lambda: editor.proposal is not None, timeout=20000)
    with psycopg.connect(postgres_url, autocommit=True) as admin:  # the server drops every other connection
        dropped = admin.execute("SELECT count(pg_terminate_backend(pid)) FROM pg_stat_activity WHERE datname ="
                                " current_database() AND pid <> pg_backend_pid()").fetchone()[0]
    assert dropped >= 1
    key(qtbot, window, Qt.Key.Key_Return)  # the save meets the dropped connection: one line, nothing saved
    assert len(shown) == 1 and "lost the connection to the server" in shown[0] and "try again" in shown[0], shown
    assert shown[0].startswith(postgres_url.rsplit("@", 1)[1])  # host:port/db, never the password
    with Project.open(postgres_url, frames_root=demo) as project:
        assert project.annotations("demo", 0) == []
    assert editor.proposal is not None  # the proposal waits on screen
    key(qtbot, window, Qt.Key.Key_Return)  # the retry opens a fresh connection
    with Project.open(postgres_url, frames_root=demo) as project:
        assert [a.source for a in project.annotations("demo", 0)] == ["prompt"]
    assert len(shown) == 1
