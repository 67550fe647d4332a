"""Whether the window can be shown: on Linux Qt aborts the process when it finds no display, so say so first."""

from __future__ import annotations

import os
import sys

from labeling.errors import BarnlabError

NO_DISPLAY = ("no display to open barnlab's window on (neither DISPLAY nor WAYLAND_DISPLAY is set): run it in a "
              "desktop session or over ssh -X, or under a virtual display (xvfb-run barnlab ...); the command-line "
              "verbs (barnlab --help) need none")


def check_display(environ=os.environ, platform: str = sys.platform) -> None:
    """Raise a one-line error where Qt would find no display: Linux without an X or Wayland display and without
    a ``QT_QPA_PLATFORM`` chosen (offscreen, vnc, ...)."""
    if not platform.startswith("linux") or environ.get("QT_QPA_PLATFORM"):
        return
    if not (environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY")):
        raise BarnlabError(NO_DISPLAY)
