"""A throwaway PostgreSQL cluster for the tests: initdb + pg_ctl on a free local port, in a temp dir.

One cluster per test session (``postgres_server``); each test gets a fresh, empty
database of its own (``postgres_url``), made by ``CREATE DATABASE ... TEMPLATE``.
The superuser's password reaches libpq the way a user's does: through a
``~/.pgpass``-style file named by ``PGPASSFILE``. initdb refuses to run as root,
so under root (CI) the server runs as the ``postgres`` system user. Where
PostgreSQL is not installed the tests that need it skip, under ``CI=true`` they fail.
"""

from __future__ import annotations

import glob
import itertools
import os
import pwd
import shutil
import socket
import subprocess
import tempfile
from pathlib import Path

import pytest

SUPERUSER, PASSWORD = "barnlab_test", "test-secret"
TEMPLATE = "barnlab_template"
SERVER_USER = "postgres"  # the system user that runs the server when the tests run as root


def postgres_bin() -> Path | None:
    """The folder of initdb/pg_ctl: on PATH, else Debian's /usr/lib/postgresql/<version>/bin (newest)."""
    found = shutil.which("initdb")
    if found:
        return Path(found).resolve().parent
    versions = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"), key=lambda p: int(Path(p).parts[-3]))
    return Path(versions[-1]).parent if versions else None


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


class PostgresServer:
    """A running cluster in ``root``; :meth:`database` hands out fresh databases."""

    def __init__(self, bin_dir: Path, root: Path, fsync: bool = False):
        self.bin, self.root, self.data = bin_dir, root, root / "data"
        self.fsync = fsync  # off for the tests (nothing crashes the machine); on for timings
        self.host, self.port = "127.0.0.1", free_port()
        self.passfile = root / "pgpass"
        self._names = itertools.count(1)
        self._as_server = os.geteuid() == 0
        if self._as_server:
            user = pwd.getpwnam(SERVER_USER)
            os.chown(root, user.pw_uid, user.pw_gid)
        (root / "pw").write_text(PASSWORD + "\n")
        self._run("initdb", "-D", self.data, "-U", SUPERUSER, "--pwfile", root / "pw", "--auth-local=trust",
                  "--auth-host=scram-sha-256", "-E", "UTF8", "--locale=C")
        self.passfile.write_text(f"{self.host}:{self.port}:*:{SUPERUSER}:{PASSWORD}\n")
        self.passfile.chmod(0o600)
        self.start()
        with self.connect("postgres") as conn:
            conn.execute(f"CREATE DATABASE {TEMPLATE}")

    def _run(self, tool: str, *args) -> None:
        command = [str(self.bin / tool), *map(str, args)]
        if self._as_server:
            command = ["runuser", "-u", SERVER_USER, "--", *command]
        done = subprocess.run(command, capture_output=True, text=True, cwd=self.root)
        if done.returncode:
            raise RuntimeError(f"{tool} failed ({done.returncode}): {done.stderr or done.stdout}")

    def start(self) -> None:
        fsync = "on" if self.fsync else "off"
        options = f"-p {self.port} -k {self.root} -c listen_addresses={self.host} -c fsync={fsync}"
        self._run("pg_ctl", "-D", self.data, "-l", self.root / "server.log", "-o", options, "-w", "start")

    def stop(self, mode: str = "fast") -> None:
        """Stop the server (``immediate`` is a crash: no shutdown checkpoint)."""
        self._run("pg_ctl", "-D", self.data, "-m", mode, "-w", "stop")

    def url(self, dbname: str, user: str = SUPERUSER) -> str:
        """A password-free URL: libpq finds the password in ``PGPASSFILE``."""
        return f"postgresql://{user}@{self.host}:{self.port}/{dbname}"

    def connect(self, dbname: str):
        import psycopg

        return psycopg.connect(self.url(dbname), autocommit=True, passfile=str(self.passfile))

    def database(self) -> str:
        """The URL of a new, empty database."""
        name = f"test_{os.getpid()}_{next(self._names)}"
        with self.connect("postgres") as conn:
            conn.execute(f"CREATE DATABASE {name} TEMPLATE {TEMPLATE}")
        return self.url(name)


def _unavailable(reason: str):
    message = f"PostgreSQL is not available ({reason}); `apt-get install -y postgresql` installs it"
    if os.environ.get("CI") == "true":
        pytest.fail(message + "; under CI=true it must be present")
    pytest.skip(message)


@pytest.fixture(scope="session")
def postgres_server():
    bin_dir = postgres_bin()
    if bin_dir is None:
        _unavailable("no initdb on PATH or in /usr/lib/postgresql/*/bin")
    try:
        import psycopg  # noqa: F401
    except ImportError:
        _unavailable("the psycopg package is not installed")
    root = Path(tempfile.mkdtemp(prefix="barnlab-pg-"))
    server = None
    try:
        server = PostgresServer(bin_dir, root)
        with pytest.MonkeyPatch.context() as patch:
            patch.setenv("PGPASSFILE", str(server.passfile))
            yield server
    finally:
        if server is not None:
            try:
                server.stop("immediate")
            except RuntimeError:
                pass  # already stopped by a test
        shutil.rmtree(root, ignore_errors=True)


@pytest.fixture
def postgres_url(postgres_server) -> str:
    """A fresh, empty database on the session's server (its password comes from ``PGPASSFILE``)."""
    return postgres_server.database()
