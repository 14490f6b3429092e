"""Shared test fixtures. Tests render with the real OSMesa backend (offscreen, CPU)."""
import os
from pathlib import Path

import pytest

os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

REPO = Path(__file__).resolve().parents[1]
REFERENCE = REPO.parent / "shared" / "reference"


@pytest.fixture(scope="session")
def reference_dir():
    """../shared/reference (real files made elsewhere); skip when this checkout has none beside it."""
    if not REFERENCE.is_dir():
        pytest.skip(f"reference data not found at {REFERENCE} (only present beside the development checkout)")
    return REFERENCE


@pytest.fixture(scope="session")
def library(tmp_path_factory):
    """The procedural library, built once per test session into a temporary folder."""
    from bindelta.assets.library import build_library

    return build_library(tmp_path_factory.mktemp("library") / "lib").parent
