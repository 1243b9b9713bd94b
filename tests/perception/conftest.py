"""Fixtures of the perception tests; the scene renderer lives in perception_scenes.py."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))  # --import-mode=importlib

from perception_scenes import Box, Scene  # noqa: E402


@pytest.fixture
def two_touching_boxes() -> Scene:
    """A red and a blue box side by side, touching along a common face."""
    return Scene(shapes=[Box((-0.04, 0.0), (0.08, 0.06, 0.05), 0.0, (0.85, 0.1, 0.1)),
                         Box((0.04, 0.0), (0.08, 0.06, 0.07), 0.0, (0.1, 0.2, 0.85))])


@pytest.fixture
def one_box() -> Scene:
    return Scene(shapes=[Box((0.02, 0.03), (0.10, 0.06, 0.08), 25.0, (0.2, 0.7, 0.3))])
