"""Shared test fixtures: the read-only shared/ folder beside the checkout, and built FMUs."""
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
TYRES = SHARED / "tyres"


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    """A build folder shared by every test of the session (each FMU is built once)."""
    return tmp_path_factory.mktemp("fmus")


@pytest.fixture(scope="session")
def built(fmu_dir):
    """name -> path of every FMU, built once per test session."""
    from cosim.build import build_all

    return build_all(fmu_dir)
