"""Shared fixtures. Real OpenSim data lives outside the repository (never copied into it): in the
folder $LBMSK_SHARED_DATA names, else in <repo>/../shared/data. Tests that need it skip, with a
one-line reason, when it is absent."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import pytest

from lbmsk import Subject

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA_ENV = "LBMSK_SHARED_DATA"
SHARED_DATA = Path(os.environ[SHARED_DATA_ENV]).expanduser() if os.environ.get(SHARED_DATA_ENV) else REPO.parent / "shared" / "data"


def shared_data(*parts: str) -> Path:
    """A file or folder of the shared OpenSim data; skips the test (one line saying why) when absent."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"needs the shared OpenSim data: {path} is absent (set {SHARED_DATA_ENV}=FOLDER)")
    return path


@pytest.fixture(scope="session")
def male() -> Subject:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return Subject("male", 25, 1.80, 80.0, dominant="right")


@pytest.fixture(scope="session")
def female() -> Subject:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return Subject("female", 22, 1.65, 60.0)


@pytest.fixture(scope="session", params=["male", "female"])
def subject(request, male, female) -> Subject:
    return male if request.param == "male" else female


@pytest.fixture(autouse=True)
def _fresh_deprecation_warnings():
    """Renamed options warn once per process; each test sees its own first use."""
    from lbmsk import _deprecation

    _deprecation._warned.clear()
    yield
