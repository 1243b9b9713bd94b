"""Shared fixtures. Data under ../shared/data (beside the repo) is optional: tests that need
it skip cleanly when it is absent."""
from __future__ import annotations

from pathlib import Path

import pytest

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data_dir() -> Path:
    """../shared/data, or skip the test when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared data not found at {SHARED_DATA}")
    return SHARED_DATA


@pytest.fixture(scope="session")
def real_capture_dirs(shared_data_dir: Path) -> list[Path]:
    """Folders of real captures, each with color.png, depth.png (mm) and intrinsics.json."""
    dirs = sorted(p for p in (shared_data_dir / "real").glob("*") if (p / "depth.png").is_file())
    if not dirs:
        pytest.skip(f"no real captures in {shared_data_dir / 'real'}")
    return dirs
