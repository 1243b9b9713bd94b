"""The one way real2sim turns results into JSON: plain types, rounded floats, sorted keys.

Rounding (one helper, two documented resolutions):
  decimals (default, 6): scene.json, eval and timings JSON. Their numbers are SI values near
    one (metres, kilograms, seconds, degrees), so a fixed resolution of 1e-6 (1 um, 1 mg)
    keeps files short and stable across platforms; changing it changes scene.json bytes.
  significant (9): `real2sim diff`, whose values are raw MjModel fields spanning many orders
    of magnitude (inertias of 1e-7 kg m^2): a fixed number of decimals would erase them.
"""
from __future__ import annotations

import json
import math

import numpy as np

SCENE_DECIMALS = 6  # decimal places of floats in scene.json and the other output JSON
DIFF_SIGNIFICANT = 9  # significant digits of floats in `real2sim diff` results


def round_float(value: float, decimals: int = SCENE_DECIMALS,
                significant: int | None = None) -> float:
    """`value` rounded to `significant` digits when given, else to `decimals` places;
    -0.0 becomes 0.0, nan and inf stay as they are."""
    if not math.isfinite(value):
        return value
    if significant is not None:
        return float(f"{value:.{significant}g}") + 0.0
    return round(value, decimals) + 0.0


def json_ready(value, digits: int = SCENE_DECIMALS, significant: int | None = None):
    """A copy with numpy types made plain, floats rounded (round_float), nan/inf as None,
    tuple and other dict keys as strings; bools and ints unchanged."""
    if isinstance(value, dict):
        return {str(k): json_ready(v, digits, significant) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v, digits, significant) for v in value]
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist(), digits, significant)
    if isinstance(value, np.generic):
        return json_ready(value.item(), digits, significant)
    if isinstance(value, float):
        return round_float(value, digits, significant) if math.isfinite(value) else None
    return value


def format_json(value) -> str:
    """json_ready(value) as indented JSON text with sorted keys and a final newline."""
    return json.dumps(json_ready(value), indent=2, sort_keys=True) + "\n"
