"""`barnlab share` (a local project onto PostgreSQL) and `barnlab server init` (schema and roles)."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("share", help="copy a local project into an empty PostgreSQL database (one transaction, "
                                     "counts verified)")
    p.add_argument("dir", metavar="PROJECT", help="local project folder")
    p.add_argument("url", metavar="URL", help="postgresql://HOST[:PORT]/DB; the password comes from PGPASSWORD, "
                                              "~/.pgpass or PGSERVICE")
    p.set_defaults(run=_share)


def _share(args) -> int:
    from labeling.errors import InputError
    from labeling.project_location import is_url
    from labeling.project_share import share_project

    if not is_url(args.url):
        raise InputError(args.url, "is not a PostgreSQL URL (postgresql://HOST[:PORT]/DB)")
    print(share_project(args.dir, args.url).describe())
    return 0
