"""Shared fixtures: the real data beside the project, skipped cleanly when absent."""

from __future__ import annotations

from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parents[1].parent / "shared"


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The ``../shared`` folder beside the checkout; tests using it skip when it is absent."""
    if not (SHARED / "data").is_dir():
        pytest.skip(f"real data folder {SHARED} is absent (only present beside the project's checkout)")
    return SHARED


@pytest.fixture(scope="session")
def embedded_mini_dataset(tmp_path_factory) -> Path:
    """The embedded dataset (seed 7) cut to 30 s per traversal, generated once per session; the
    tile and SLURM tests copy it into their projects."""
    from placebench.pipeline import generate_embedded

    folder = tmp_path_factory.mktemp("embedded-mini") / "embedded"
    generate_embedded(folder, seed=7, duration_s=30)
    return folder
