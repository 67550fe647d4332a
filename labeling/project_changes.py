"""Noticing other sessions' commits to a project: PostgreSQL's LISTEN/NOTIFY, SQLite's data_version.

On a shared project every change to a frame or a claim sends a notification on
:data:`CHANNEL` inside its transaction (PostgreSQL delivers it at commit); a
watcher holds a connection of its own that LISTENs, and the app waits on its
socket, so nothing polls. SQLite has no notifications: ``PRAGMA data_version``
changes when another connection has committed, which the app checks on a timer
(processes on one machine).
"""

from __future__ import annotations

CHANNEL = "barnlab_changes"
CONNECT_TIMEOUT = 10  # seconds


class DataVersionWatch:
    """SQLite: whether another connection committed since the last look (one cheap statement)."""

    def __init__(self, project):
        self._project = project
        self._last = project.data_version()

    def fileno(self) -> int | None:
        return None  # nothing to wait on: check on a timer

    def changed(self) -> bool:
        version = self._project.data_version()
        changed, self._last = version != self._last, version
        return changed

    def close(self) -> None:
        pass


class NotifyWatch:
    """PostgreSQL: a LISTENing connection; :meth:`changed` reads the notifications that arrived."""

    def __init__(self, url: str, label: str):
        import psycopg

        from labeling.project_server_errors import server_errors

        self._label = label
        with server_errors(label):
            self._connection = psycopg.connect(url, autocommit=True, connect_timeout=CONNECT_TIMEOUT,
                                               application_name="barnlab-listen")
            self._connection.execute(f"LISTEN {CHANNEL}")

    def fileno(self) -> int:
        return self._connection.fileno()

    def changed(self) -> bool:
        from labeling.project_server_errors import server_errors

        with server_errors(self._label):
            pgconn = self._connection.pgconn
            pgconn.consume_input()
            arrived = False
            while pgconn.notifies() is not None:
                arrived = True
            return arrived

    def close(self) -> None:
        self._connection.close()


def watch_changes(project) -> DataVersionWatch | NotifyWatch:
    """A watcher of other sessions' commits to ``project``."""
    return NotifyWatch(project.location, project.label) if project.shared else DataVersionWatch(project)
