"""Core messages name settings in words, never a CLI option: the app shows them in dialogs, where "--fps" means
nothing. The CLI says the option (``BarnlabError.setting`` and ``app.cli.SETTING_OPTIONS``)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

from app.cli import SETTING_OPTIONS
from labeling.errors import BarnlabError, InputError

ROOT = Path(__file__).resolve().parents[1]
OPTION = re.compile(r"(?<![\w-])--[a-z{]")  # "--fps", and "--{}" (an f-string's f"--{name}")
COMMAND = re.compile(r"`barnlab [^`]*`")  # a whole command to run in a terminal may name its options


def core_strings(package: Path) -> list[tuple[str, int, str]]:
    """``(file, line, text)`` of every string in ``package``'s modules but docstrings; an f-string's values read
    ``{}``."""
    found = []
    for path in sorted(package.rglob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        skip = {id(node.body[0].value) for node in ast.walk(tree)
                if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
                and node.body and isinstance(node.body[0], ast.Expr) and isinstance(node.body[0].value, ast.Constant)}
        for node in ast.walk(tree):
            if isinstance(node, ast.JoinedStr):
                skip |= {id(part) for part in node.values}
                text = "".join(p.value if isinstance(p, ast.Constant) else "{}" for p in node.values)
            elif isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip:
                text = node.value
            else:
                continue
            found.append((path.relative_to(package.parent).as_posix(), node.lineno, text))
    return found


def naming_options(package: Path) -> list[str]:
    """``file:line: text`` of each string in ``package`` that names a CLI option."""
    return [f"{file}:{line}: {text!r}" for file, line, text in core_strings(package)
            if OPTION.search(COMMAND.sub("", text))]


def test_no_core_string_names_a_cli_option():
    named = naming_options(ROOT / "labeling") + naming_options(ROOT / "reconstruction")
    assert named == [], "name the setting in words and pass setting=...:\n" + "\n".join(named)


def test_the_scan_finds_an_option_however_the_text_is_built(tmp_path):
    core = tmp_path / "core"
    core.mkdir()
    (core / "bad.py").write_text('"""Run with ``--fps 10`` (a docstring may say it)."""\n'
                                 'flag = "fps"\n'
                                 'A = "video does not state its frame rate; pass --fps"\n'
                                 'B = f"--{flag} must be positive"\n'
                                 'C = "must be positive (" "--depth-scale)"\n'
                                 'D = f"run `barnlab check {flag} " "--recover NEW` to recover it"\n')
    found = sorted(line.split(": ")[0] for line in naming_options(core))
    assert found == ["core/bad.py:3", "core/bad.py:4", "core/bad.py:5"]


def test_every_setting_a_core_error_names_has_its_cli_option():
    settings = {keyword.value.value for package in ("labeling", "reconstruction")
                for path in (ROOT / package).rglob("*.py") for keyword in ast.walk(ast.parse(path.read_text()))
                if isinstance(keyword, ast.keyword) and keyword.arg == "setting"
                and isinstance(keyword.value, ast.Constant) and keyword.value.value is not None}
    assert {"frame rate", "replace", "folds", "model file"} <= settings
    assert sorted(settings - set(SETTING_OPTIONS)) == []


def test_the_cli_says_the_option_in_place_of_the_words_or_after_them():
    error = InputError("/runs/walk.mp4", "frame rate must be positive, got 0", setting="frame rate")
    assert str(error) == "/runs/walk.mp4: frame rate must be positive, got 0"
    assert error.naming("--fps") == "/runs/walk.mp4: --fps must be positive, got 0"
    error = InputError("/runs/walk.mp4", "video does not state its frame rate; give one", setting="frame rate")
    assert error.naming("--fps") == "/runs/walk.mp4: video does not state its frame rate; give one (--fps)"
    error = BarnlabError("folds must be 2 or more", setting="folds")
    assert error.naming("--folds") == "--folds must be 2 or more"
    assert BarnlabError("frame rates differ", setting="frame rate").naming("--fps") == "frame rates differ (--fps)"
