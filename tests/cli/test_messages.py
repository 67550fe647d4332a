"""Messages a user reads: long file names shortened, error lines on a line of their own, OSErrors as one line."""

from __future__ import annotations

import io

from app.cli import main
from app.progress_bar import ProgressBar, end_line
from labeling.errors import InputError, shorten


def test_long_names_keep_their_start_and_end():
    name = "/data/barn/" + "x" * 300 + "/frame_000123.png"
    short = shorten(name)
    assert len(short) == 100 and short.startswith("/data/barn/") and short.endswith("x/frame_000123.png")
    assert "..." in short and shorten("/short/name.png") == "/short/name.png"
    error = InputError(name, "image is truncated")
    assert str(error) == f"{short}: image is truncated" and error.path.as_posix() == name


def test_end_line_finishes_only_an_unfinished_bar():
    stream = io.StringIO()
    bar = ProgressBar("import", stream)
    bar(3, 10, "frame 3")
    end_line()
    assert stream.getvalue().endswith("\n") and stream.getvalue().count("\n") == 1
    end_line()
    bar(10, 10, "done")
    end_line()
    assert stream.getvalue().count("\n") == 2


def test_an_unexpected_os_error_is_one_line(tmp_path, capsys):
    from tests.support.labeled_project import make_project

    make_project(tmp_path / "p", {"a": 2}).close()
    (tmp_path / "file.txt").write_text("not a folder")
    assert main(["export", str(tmp_path / "p"), str(tmp_path / "file.txt" / "out"), "--format", "coco"]) == 1
    err = capsys.readouterr().err
    assert err.splitlines()[-1].startswith(f"barnlab: error: {tmp_path / 'file.txt'}") and "Traceback" not in err
