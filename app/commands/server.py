"""`barnlab share` (a local project onto PostgreSQL), `barnlab server init` (schema and roles), `delete-run`."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("share", help="copy a local project into an empty PostgreSQL database (one transaction, "
                                     "counts verified)")
    p.add_argument("dir", metavar="PROJECT", help="local project folder")
    p.add_argument("url", metavar="URL", help="postgresql://HOST[:PORT]/DB; the password comes from PGPASSWORD, "
                                              "~/.pgpass or PGSERVICE")
    p.set_defaults(run=_share)

    p = sub.add_parser("server", help="set up a PostgreSQL database for a shared project")
    actions = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    init = actions.add_parser("init", help="create (or upgrade) the schema and grant the annotator and manager roles")
    init.add_argument("url", metavar="URL", help="postgresql://HOST[:PORT]/DB, as a user that may create roles")
    for role, may in (("annotator", "label, not delete runs"), ("manager", "also runs, classes, splits")):
        init.add_argument(f"--{role}", default=f"barnlab_{role}", help=f"the {role} role's name ({may})")
    init.set_defaults(run=_init)

    p = sub.add_parser("delete-run", help="delete a run with its frames and annotations (not its files)")
    p.add_argument("dir", metavar="PROJECT", help="project folder or postgresql://HOST/DB")
    p.add_argument("run_name", metavar="RUN")
    p.set_defaults(run=_delete_run)


def _init(args) -> int:
    from labeling.project import Project
    from labeling.project_location import server_label
    from labeling.project_server import init_server

    for statement in init_server(args.url, Project._fill_new, args.annotator, args.manager):
        print(statement)
    print(f"{server_label(args.url)}: shared project ready for roles {args.annotator} and {args.manager}")
    return 0


def _delete_run(args) -> int:
    from labeling.project import Project

    with Project.open(args.dir) as project:
        project.delete_run(args.run_name)
        print(f"deleted run {args.run_name!r} from {project.public_location}")
    return 0


def _share(args) -> int:
    from labeling.errors import InputError
    from labeling.project_location import is_url
    from labeling.project_share import share_project

    if not is_url(args.url):
        raise InputError(args.url, "is not a PostgreSQL URL (postgresql://HOST[:PORT]/DB)")
    print(share_project(args.dir, args.url).describe())
    return 0
