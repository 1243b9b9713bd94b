"""Range checks of training TOMLs, run when a config is loaded: a value out of range (steps =
0, a negative learning rate) was taken, and caches that take minutes were built before
anything failed."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

from real2sim.config import is_finite_number
from real2sim.errors import ConfigError

# The step settings every trainer has: (field, smallest allowed value, bound allowed);
# threads = 0 leaves torch its own thread count (configs/full_gpu.toml).
COMMON_BOUNDS = (("steps", 1, True), ("batch_size", 1, True), ("lr", 0.0, False),
                 ("weight_decay", 0.0, True), ("checkpoint_every", 1, True),
                 ("log_every", 1, True), ("time_budget_s", 0.0, True), ("threads", 0, True))


def check_bounds(cfg: Any, path: str | Path, bounds: Sequence[tuple[str, float, bool]]) -> None:
    """ConfigError naming the file, key, value, bound and default of the first field of
    `bounds` whose value is not a finite number at or above (inclusive) / above its bound."""
    for key, low, inclusive in bounds:
        value = getattr(cfg, key)
        if not (is_finite_number(value) and (value >= low if inclusive else value > low)):
            bound = f">= {low}" if inclusive else f"> {low}"
            raise ConfigError(f"{path}: {key} = {value}; must be {bound} (default "
                              f"{getattr(type(cfg)(), key)})")


def check_fraction_below_one(cfg: Any, path: str | Path, key: str, why: str) -> None:
    """ConfigError when cfg.<key> (already checked against its lower bound) is 1 or more;
    `why` says what the share is for."""
    value = getattr(cfg, key)
    if value >= 1.0:
        raise ConfigError(f"{path}: {key} = {value}; must be below 1 ({why})")
