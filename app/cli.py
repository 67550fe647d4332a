"""The ``barnlab`` command line. Each command lives in ``app/commands/<name>.py``.

Commands import their heavy libraries (Qt, Open3D, VTK, onnxruntime) inside
their ``run`` function, so ``barnlab --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from app.progress_bar import end_line
from labeling.errors import BarnlabError

# The option that sets each setting a core error names (``BarnlabError.setting``).
SETTING_OPTIONS = {"run name": "--name", "stride": "--stride", "frames": "--frames", "prompts": "--box/--point",
                   "source and target frames": "--from/--to", "replace": "--force", "test runs": "--test-run",
                   "start and duration": "--start/--duration", "start": "--start", "duration": "--duration",
                   "intrinsics": "--intrinsics", "depth scale": "--depth-scale", "frame rate": "--fps",
                   "path mode": "--paths", "root folder": "--root", "models folder": "--models",
                   "model file": "--model-file", "folds": "--folds", "mask choice": "--choice",
                   "bin width": "--bin"}

# Modules in app/commands, each with ``register(subparsers)``; listed in help order.
COMMAND_MODULES = (
    "project",
    "server",
    "demo",
    "importing",
    "segment",
    "evaluate",
    "objects",
    "propagation",
    "annotations",
    "team",
    "dataset",
    "reconstruct",
    "volume",
    "batch",
)


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    """The ``barnlab`` parser and its commands' parsers by name."""
    parser = argparse.ArgumentParser(
        prog="barnlab",
        description="Label cows and silage in RGB-D barn runs, build leak-free splits, export training sets "
                    "and preview masked TSDF reconstructions. `barnlab [PROJECT]` opens the app.")
    parser.add_argument("--version", action="version", version=f"barnlab {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(f"app.commands.{name}").register(sub)
    return parser, sub.choices


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("barnlab")
    except PackageNotFoundError:
        return "0+unknown"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser, commands = build_parser()
    if not argv or (not argv[0].startswith("-") and argv[0] not in commands):
        argv = ["gui", *argv]
    args = parser.parse_args(argv)
    _report_notices()
    try:
        return args.run(args) or 0
    except BarnlabError as exc:
        option = SETTING_OPTIONS.get(exc.setting)
        return _fail(exc.naming(option) if option else str(exc))
    except OSError as exc:  # last resort: a failed file operation that no core function turned into an error
        from labeling.atomic import os_error_message

        return _fail(os_error_message(exc))
    except KeyboardInterrupt:
        end_line()
        print("barnlab: interrupted", file=sys.stderr)
        return 130


def _fail(message: str) -> int:
    end_line()
    print(f"barnlab: error: {message}", file=sys.stderr)
    return 1


class _Notices(logging.Handler):
    """Prints the core's notices (the ``barnlab`` logger, e.g. stale staging removed) as ``barnlab: ...`` lines."""

    def emit(self, record: logging.LogRecord) -> None:
        end_line()
        print(f"barnlab: {record.getMessage()}", file=sys.stderr)


def _report_notices() -> None:
    logger = logging.getLogger("barnlab")
    if not any(isinstance(h, _Notices) for h in logger.handlers):
        logger.addHandler(_Notices())


if __name__ == "__main__":
    sys.exit(main())
