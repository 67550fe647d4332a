"""`barnlab server init`: a shared project's schema and the two roles that use it.

The annotator role may read everything and label (annotations, frame status, claims) but
not drop, alter or delete runs; the manager role may also change runs, classes and
splits. Both are group roles without login: a person logs in as their own user,
made a member (``CREATE ROLE ann LOGIN IN ROLE barnlab_annotator``). Tables stay
owned by whoever ran ``server init``, so neither role can drop or alter one.
Running it again (after an upgrade added tables) grants on the new tables too.
"""

from __future__ import annotations

from labeling.errors import InputError
from labeling.project_location import server_label
from labeling.project_postgres import ServerDatabase
from labeling.project_schema import create_server_database, open_server_database

ANNOTATOR, MANAGER = "barnlab_annotator", "barnlab_manager"

# (statement, role it grants to); {role} is filled in. Tables a later migration adds get their grants here.
GRANTS = (
    ("GRANT USAGE ON SCHEMA public TO {role}", "annotator"),
    ("GRANT SELECT ON ALL TABLES IN SCHEMA public TO {role}", "annotator"),
    ("GRANT USAGE ON ALL SEQUENCES IN SCHEMA public TO {role}", "annotator"),
    ("GRANT INSERT, UPDATE, DELETE ON annotations TO {role}", "annotator"),
    ("GRANT UPDATE (status, version, edited_by) ON frames TO {role}", "annotator"),  # a change counts a version
    ("GRANT INSERT, UPDATE, DELETE ON claims TO {role}", "annotator"),  # opening a frame claims it
    ("GRANT USAGE ON SCHEMA public TO {role}", "manager"),
    ("GRANT SELECT, INSERT, UPDATE, DELETE ON ALL TABLES IN SCHEMA public TO {role}", "manager"),
    ("GRANT USAGE ON ALL SEQUENCES IN SCHEMA public TO {role}", "manager"),
)


def init_server(url: str, fill, annotator: str = ANNOTATOR, manager: str = MANAGER) -> list[str]:
    """Make (or migrate) the shared project at ``url`` and grant the roles; returns the statements it ran.

    ``fill`` inserts a new project's starting rows (``Project._fill_new``). It needs a
    user that may create roles (a superuser, or one with CREATEROLE).
    """
    label = server_label(url)
    probe = ServerDatabase(url, label)
    try:
        empty = not probe.table_names()
    finally:
        probe.close()
    if empty:
        create_server_database(url, fill)
    db = open_server_database(url)
    roles = {"annotator": annotator, "manager": manager}
    done = []
    try:
        with db.transaction():
            existing = {row[0] for row in db.execute("SELECT rolname FROM pg_roles")}
            for name in roles.values():
                if not name.isidentifier():
                    raise InputError(label, f"role name {name!r} must be letters, digits and underscores")
                if name not in existing:
                    done.append(f"CREATE ROLE {name} NOLOGIN")
                    db.execute(done[-1])
            for statement, role in GRANTS:
                done.append(statement.format(role=roles[role]))
                db.execute(done[-1])
    finally:
        db.close()
    return done
