"""Fixtures of the sim tests."""
from __future__ import annotations

import contextlib
import sys
from pathlib import Path

import pytest

from real2sim.errors import SimulationError

sys.path.insert(0, str(Path(__file__).resolve().parent))  # sim_scenes.py (--import-mode=importlib)

# The start of the one SimulationError that means "this machine cannot render offscreen"
# (real2sim/sim/render.py, _make_renderer); any other SimulationError is a real failure.
OFFSCREEN_UNAVAILABLE = "offscreen rendering is unavailable"


@pytest.fixture
def offscreen():
    """`with offscreen(): render_camera(...)`: skips the test when offscreen rendering is
    unavailable on this machine, lets every other error fail it."""
    @contextlib.contextmanager
    def guard():
        try:
            yield
        except SimulationError as exc:
            if not str(exc).startswith(OFFSCREEN_UNAVAILABLE):
                raise
            pytest.skip(str(exc))
    return guard
