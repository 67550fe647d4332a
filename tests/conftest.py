"""Shared fixtures. Qt runs offscreen; real TUM data comes from ../shared/data."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"
ARTIFACTS = REPO / "test-artifacts"


def shared_data(name: str) -> Path:
    """Path of a data set in ../shared/data; skip when absent, fail under CI=true."""
    path = SHARED_DATA / name
    if not path.is_dir():
        message = f"real test data {path} is absent (it ships beside the repository as ../shared/data)"
        if os.environ.get("CI") == "true":
            pytest.fail(message + "; under CI=true it must be present")
        pytest.skip(message)
    return path


@pytest.fixture
def fr1_rpy() -> Path:
    return shared_data("tum_fr1_rpy_0_119")


@pytest.fixture
def fr3_walking() -> Path:
    return shared_data("tum_fr3_walking_xyz_1")


@pytest.fixture
def artifacts() -> Path:
    ARTIFACTS.mkdir(exist_ok=True)
    return ARTIFACTS


from tests.support.postgres_server import postgres_server, postgres_url  # noqa: E402,F401 (fixtures)
from tests.support.store_backends import store_location  # noqa: E402,F401 (fixture: each backend in turn)
