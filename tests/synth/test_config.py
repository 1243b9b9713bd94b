"""SynthConfig.validate: a bad value is named in one line before any scene is made."""
import dataclasses

import pytest

from real2sim.errors import ConfigError
from real2sim.synth.config import SynthConfig


def test_the_defaults_validate():
    assert SynthConfig().validate() == SynthConfig()


@pytest.mark.parametrize("change, fragment", [
    ({"table_size_m": (0.0, 0.0)}, "need 3 numbers"),  # was an internal error (unpacking)
    ({"table_size_m": (1.0, 0.8, 0.0)}, "must be > 0"),
    ({"distance_range_m": (1.2, 0.4)}, "low <= high"),
    ({"bin_objects": (3,)}, "need 2 numbers"),
    ({"hole_radius_px": (2.0, float("nan"))}, "need 2 numbers"),
    ({"fx": 0.0}, "synth.fx"),
    ({"timestep_s": -0.004}, "synth.timestep_s"),
])
def test_a_malformed_number_is_refused_with_its_name(change, fragment):
    with pytest.raises(ConfigError, match=fragment) as error:
        dataclasses.replace(SynthConfig(), **change).validate()
    assert f"synth.{next(iter(change))}" in str(error.value)
