"""psycopg's failures as one line naming the server (``host:port/db``, never the password).

A refused connection, a wrong or missing password, a missing database or role,
a lost connection and a refused permission are a user's situation: each becomes
an :class:`~labeling.errors.InputError`. The transaction they interrupted is
rolled back by psycopg. Integrity and programming errors stay bugs (tracebacks).
"""

from __future__ import annotations

import re

from labeling.errors import InputError
from labeling.project_database import DiskFull, ReadOnlyProject, translated

PASSWORD_SOURCES = "PGPASSWORD, ~/.pgpass or PGSERVICE; barnlab stores no password"
RETRY = "nothing was changed, try again"


class PermissionRefused(InputError):
    """The server refused the statement to this role (an annotator dropping or deleting runs)."""


class ServerUnreachable(InputError):
    """The server cannot be reached, refused the login, or the connection was lost."""


# (pattern in libpq's text, the problem as a user reads it)
_CONNECT_PROBLEMS = (
    (r"password authentication failed for user \"([^\"]*)\"",
     r"wrong password for user \1 (barnlab reads it from " + PASSWORD_SOURCES + ")"),
    (r"no password supplied", "the server asks for a password and none was found (" + PASSWORD_SOURCES + ")"),
    (r"database \"([^\"]*)\" does not exist", r"no database \1 on the server (create it with createdb, then "
                                              r"`barnlab new` or `barnlab server init`)"),
    (r"role \"([^\"]*)\" does not exist", r"no user \1 on the server"),
    (r"Connection refused", "the server refused the connection (is PostgreSQL running and listening there?)"),
    (r"could not translate host name", "unknown host name"),
    (r"timeout expired", "no answer from the server (timed out)"),
    (r"No such file or directory", "no PostgreSQL server listening on that socket"),
)
_LOST = ("server closed the connection", "terminating connection", "connection is lost", "consuming input failed",
         "the connection is closed", "SSL SYSCALL error", "could not receive data", "could not send data")


def translate(exc: Exception, label: str) -> InputError | None:
    """The user-facing error for a psycopg failure on the server ``label``; None where it is a bug."""
    import psycopg
    from psycopg import errors
    from psycopg_pool import PoolTimeout

    text = " ".join(str(exc).split())
    if isinstance(exc, errors.InsufficientPrivilege):
        detail = text.removeprefix("permission denied ").strip()
        return PermissionRefused(label, f"permission denied ({detail}): your role may not do this; "
                                        "nothing was changed, ask the project's manager")
    if isinstance(exc, PoolTimeout):
        return ServerUnreachable(label, f"no connection to the server within the timeout; {RETRY}")
    if isinstance(exc, errors.ReadOnlySqlTransaction):
        return ReadOnlyProject(label, "the server is read-only (a standby?); nothing was changed")
    if isinstance(exc, errors.DiskFull):
        return DiskFull(label, "the server's disk is full: the change was not saved")
    if isinstance(exc, (errors.SerializationFailure, errors.DeadlockDetected, errors.LockNotAvailable,
                        errors.QueryCanceled)):
        return InputError(label, f"another client's change got in the way ({text}); {RETRY}")
    if not isinstance(exc, (psycopg.OperationalError, psycopg.InterfaceError)):
        return None
    for pattern, problem in _CONNECT_PROBLEMS:
        found = re.search(pattern, text)
        if found:
            return ServerUnreachable(label, found.expand(problem))
    if any(sign in text for sign in _LOST) or isinstance(exc, errors.AdminShutdown):
        return ServerUnreachable(label, f"lost the connection to the server ({_short(text)}); an unfinished change "
                                        f"was rolled back, {RETRY}")
    return ServerUnreachable(label, f"cannot use the server ({_short(text)})")


def _short(text: str) -> str:
    """libpq's message without its 'connection to server at ... failed:' preamble."""
    return re.sub(r"^(connection failed: )?(connection to server at [^:]*?failed: )?", "", text)[:200]


def server_errors(label: str):
    """Raise psycopg failures inside the block as the errors :func:`translate` gives."""
    import psycopg

    return translated(psycopg.Error, translate, label)
