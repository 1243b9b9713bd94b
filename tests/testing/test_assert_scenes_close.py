"""assert_scenes_close: silent when equal, a readable AssertionError when not."""
from __future__ import annotations

from pathlib import Path

import pytest

from real2sim.errors import SimulationError
from real2sim.testing import assert_scenes_close

XML = """<mujoco>
  <option timestep="{dt}"/>
  <worldbody>
    <body name="box_00" pos="{x} 0 0.05">
      <freejoint/>
      <geom name="box_00_collision" type="box" size="0.05 0.05 0.05" mass="{mass}"/>
    </body>
  </worldbody>
</mujoco>
"""


def write(path: Path, x: float = 0.0, mass: float = 1.0, dt: float = 0.002) -> Path:
    path.write_text(XML.format(x=x, mass=mass, dt=dt))
    return path


def test_equal_scenes_pass_and_return_the_diff(tmp_path: Path) -> None:
    diff = assert_scenes_close(write(tmp_path / "a.xml"), write(tmp_path / "b.xml", x=0.0004))
    assert diff.equal


def test_differences_raise_readable_assertion(tmp_path: Path) -> None:
    a = write(tmp_path / "a.xml")
    b = write(tmp_path / "b.xml", x=0.01, mass=1.2, dt=0.001)
    with pytest.raises(AssertionError) as info:
        assert_scenes_close(a, b)
    text = str(info.value)
    assert text.startswith("scenes differ beyond tolerance")
    assert "changed body 'box_00' world_pos" in text and "delta=10 mm > tol 1 mm" in text
    assert "changed body 'box_00' mass: A=1 B=1.2" in text
    assert "changed option 'option' timestep" in text
    # looser tolerances accept the same pair
    assert_scenes_close(a, write(tmp_path / "c.xml", x=0.01), pos_tol=0.02)


def test_broken_scene_is_an_error_not_a_difference(tmp_path: Path) -> None:
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(SimulationError, match="bad.xml"):
        assert_scenes_close(bad, write(tmp_path / "a.xml"))
