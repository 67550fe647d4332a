"""Where a project lives: a local folder, or a PostgreSQL URL for a shared project.

A shared project's URL is a libpq connection URI (``postgresql://HOST[:PORT]/DB``,
``sslmode`` and the other parameters passed through). Its password comes from
libpq's own sources (``PGPASSWORD``, ``~/.pgpass``, ``PGSERVICE``); barnlab never
stores one: :func:`public_url` strips it before a URL is shown or remembered.
Each client keeps the shared project's cache (embeddings, reconstructions) in
a folder of its own keyed by host, port and database, and finds the frames
under its own mount of the project's frames root (``BARNLAB_FRAMES_ROOT``).
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

from labeling.errors import InputError

URL_SCHEMES = ("postgresql://", "postgres://")
FRAMES_ROOT_ENV = "BARNLAB_FRAMES_ROOT"
CACHE_ENV = "BARNLAB_SHARED_CACHE"


def is_url(location: str | Path) -> bool:
    """Whether ``location`` names a shared project on a PostgreSQL server rather than a folder."""
    return isinstance(location, str) and location.startswith(URL_SCHEMES)


def conninfo(url: str) -> dict[str, str]:
    """The URL's connection parameters, libpq's environment (PGHOST, PGPORT, ...) filling the gaps."""
    import psycopg
    from psycopg.conninfo import conninfo_to_dict

    try:
        params = {k: str(v) for k, v in conninfo_to_dict(url).items() if v is not None}
    except psycopg.ProgrammingError as exc:  # libpq's parse error
        raise InputError(public_url(url), f"is not a valid PostgreSQL URL ({str(exc).strip()})") from None
    if "service" in params:
        return params
    for key, env in (("host", "PGHOST"), ("port", "PGPORT"), ("dbname", "PGDATABASE"), ("user", "PGUSER")):
        if key not in params and os.environ.get(env):
            params[key] = os.environ[env]
    return params


def server_label(url: str) -> str:
    """``host:port/db`` of a shared project's URL (never its password), for messages."""
    params = conninfo(url)
    if "service" in params and "dbname" not in params:
        return f"service {params['service']}"
    host = params.get("host") or "localhost"
    return f"{host}:{params.get('port') or 5432}/{params.get('dbname') or params.get('user') or '?'}"


def public_url(url: str) -> str:
    """``url`` without its password (in the user-info part or as a ``password`` parameter)."""
    url = re.sub(r"^(postgres(?:ql)?://[^/@:]*):[^/@]*@", r"\1@", url)
    return re.sub(r"([?&])password=[^&]*&?", r"\1", url).rstrip("?&")


def shared_cache_dir(url: str) -> Path:
    """This client's cache folder for the shared project at ``url``: one per host, port and database.

    Under ``$BARNLAB_SHARED_CACHE``, else the user cache folder (``~/.cache/barnlab/shared`` on Linux).
    """
    base = os.environ.get(CACHE_ENV)
    root = Path(base) if base else _cache_home() / "barnlab" / "shared"
    return root / re.sub(r"[^A-Za-z0-9._-]+", "_", server_label(url).replace(":", "_").replace("/", "_"))


def frames_root(explicit: str | Path | None) -> Path | None:
    """This client's mount of the shared frames root: ``explicit`` (a setting), else ``$BARNLAB_FRAMES_ROOT``."""
    chosen = explicit or os.environ.get(FRAMES_ROOT_ENV)
    return Path(chosen).expanduser().resolve() if chosen else None


def _cache_home() -> Path:
    if sys.platform == "win32":
        return Path(os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local")
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches"
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
