"""Opening a project: its database (a folder's SQLite file or a shared PostgreSQL one), cache and frame paths.

A local project is a folder: ``barnlab.sqlite`` (WAL mode), the cache folder, and
its frames, stored relative to the folder where they lie inside it. A shared
project is a PostgreSQL URL (:mod:`labeling.project_location`): its frames are
stored relative to the project's frames root, which each client maps to its own
mount, and its cache is a per-client folder keyed by host, port and database.
"""

from __future__ import annotations

from pathlib import Path
from labeling.errors import InputError
from labeling.project_backend import Backend
from labeling.project_database import ReadOnlyProject
from labeling.project_location import FRAMES_ROOT_ENV, is_url, public_url, server_label, shared_cache_dir
from labeling.project_location import frames_root as resolve_frames_root
from labeling.project_schema import DB_NAME, create_database, create_server_database, open_database, \
    open_server_database
from labeling.staging import sweep_project

CACHE_NAME = "cache"


class ProjectAccess:
    """A project's database and where its files live. Use :meth:`create` or :meth:`open`."""

    def __init__(self, database: Backend, location: str | Path, root: Path | None, cache_dir: Path):
        self._db = database
        self.location = location  # what :meth:`open` takes to open it again: a folder or the URL
        self._root = root
        self.cache_dir = cache_dir

    @classmethod
    def _fill_new(cls, db: Backend) -> None:
        """Insert what a new project starts with (its default classes)."""
        raise NotImplementedError

    @classmethod
    def create(cls, location: str | Path, frames_root: str | Path | None = None):
        """A new project: in ``location``, a folder (which may exist but must not hold a project),
        or a PostgreSQL URL naming an empty database (``frames_root``: as for :meth:`open`)."""
        if is_url(location):
            create_server_database(location, cls._fill_new)
            return cls.open(location, frames_root=frames_root)
        folder = Path(location).expanduser().resolve()
        if (folder / DB_NAME).exists():
            raise InputError(folder / DB_NAME, "already exists; a new project never replaces a project database")
        if folder.exists() and not folder.is_dir():
            raise InputError(folder, "is a file, not a folder")
        create_database(folder, cls._fill_new)
        return cls.open(folder)

    @classmethod
    def open(cls, location: str | Path, write: bool = True, frames_root: str | Path | None = None):
        """Open an existing project (a folder or a URL), migrating its schema if it is older than this version.

        A local project that cannot be written is refused (:class:`ReadOnlyProject`),
        or, with ``write=False`` (commands that only read), opened read-only. A shared
        project's frames are found under ``frames_root``, else ``$BARNLAB_FRAMES_ROOT``.
        """
        if is_url(location):
            project = cls(open_server_database(location), location, resolve_frames_root(frames_root),
                          shared_cache_dir(location))
            project.cache_dir.mkdir(parents=True, exist_ok=True)
            return project
        folder = Path(location).expanduser().resolve()
        project = cls(open_database(folder, write), folder, folder, folder / CACHE_NAME)
        if not project.readonly:
            sweep_project(folder)
            project.cache_dir.mkdir(exist_ok=True)
        return project

    @property
    def shared(self) -> bool:
        """Whether this is a shared project on a PostgreSQL server."""
        return is_url(self.location)

    @property
    def label(self) -> str:
        """The project as messages name it: its folder, or the server's ``host:port/db`` (never a password)."""
        return server_label(self.location) if self.shared else str(self.location)

    @property
    def public_location(self) -> str:
        """The location to show or remember: the folder, or the URL without its password."""
        return public_url(self.location) if self.shared else str(self.location)

    @property
    def folder(self) -> Path:
        """Where the frames' relative paths start (and imported runs go): the project folder, or for a shared
        project this client's mount of its frames root; one clear error where it has none."""
        if self._root is not None and self._root.is_dir():
            return self._root
        if self._root is None:
            raise InputError(self.label, f"this client has no frames root for the shared project: set "
                                         f"{FRAMES_ROOT_ENV} (or the app's frames root) to your mount of its frames")
        raise InputError(self._root, f"the frames root of {self.label} is not mounted here (no such folder); "
                                     f"mount it, or point {FRAMES_ROOT_ENV} at your mount")

    @property
    def readonly(self) -> bool:
        """Whether the project was opened read-only: every change raises :class:`ReadOnlyProject`."""
        return self._db.readonly

    def require_writable(self, why: str) -> None:
        """Raise :class:`ReadOnlyProject`, saying ``why`` the work needs to write, on a read-only project."""
        if self.readonly:
            raise ReadOnlyProject(self._db.path, f"{why}, so nothing was done")

    def close(self) -> None:
        self._db.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _transaction(self):
        """A ``with`` block that is one transaction (see :meth:`Backend.transaction`)."""
        return self._db.transaction()

    def integrity_check(self) -> str:
        return self._db.integrity_check()

    # ----- paths ---------------------------------------------------------

    def _store_path(self, path: Path | None) -> str | None:
        if path is None:
            return None
        path = Path(path).resolve()
        try:
            return path.relative_to(self.folder).as_posix()
        except ValueError:
            return str(path)

    def _load_path(self, stored: str | None) -> Path | None:
        if stored is None:
            return None
        path = Path(stored)
        return path if path.is_absolute() else self.folder / path
