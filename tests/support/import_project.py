"""The project that import tests import into, and the check that a failed import left it as it was."""

from __future__ import annotations

from pathlib import Path

import pytest

from labeling.project import Project


@pytest.fixture
def project(tmp_path: Path):
    with Project.create(tmp_path / "project") as p:
        yield p


def assert_unchanged(project: Project) -> None:
    """A failed import leaves no run row and no runs/ folder."""
    assert project.runs() == []
    assert not (project.folder / "runs").exists()
