"""Shared fixtures. Real OpenSim data lives in ../shared/data beside the repository (never copied
into it); tests that need it skip when it is absent."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from lbmsk import Subject

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"


def shared_data(*parts: str) -> Path:
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"shared test data not present: {path}")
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
