"""A written scene's checks under MuJoCo's default options and its push test, started on a
second thread while its settle check steps on this one.

MuJoCo's mj_step releases the GIL, so two checks of a 7-body scene take 0.39-0.51 s side by
side against 0.74 s one after the other (a quiet 2-core machine; by then the decomposition
pool is idle). A build asks for these results only for the scene it keeps, and most builds
keep the first scene they write, so starting them early costs a second core that would idle.

Results are found by the digest of every byte MuJoCo reads (write.model_key): a scene that
repair or a fallback attempt rewrote is checked anew, never answered from an older file, and
the answer is the one the same check would give when run in order (the simulation is
deterministic and its model is loaded on this thread).
"""
from __future__ import annotations

import copy
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING

from real2sim.config import ValidationConfig
from real2sim.errors import SimulationError

if TYPE_CHECKING:
    from real2sim.types import StabilityReport

# MuJoCo and the sim modules are imported by the methods: the pipeline makes a ChecksAhead
# before its first MuJoCo stage, which should be charged that import (timings.json).


class ChecksAhead:
    """Default-options check and push test of scenes as they are written (start), looked up
    when needed (default_options, push). A scene that cannot be digested (an <include>) is
    checked in order when asked. Call close() when the build ends."""

    def __init__(self, cfg: ValidationConfig):
        self.cfg = cfg
        self._runs: dict[str, tuple[Future | None, Future | None]] = {}
        self._pool: ThreadPoolExecutor | None = None  # started with the first check

    def start(self, xml_path: str | Path) -> None:
        from real2sim.sim.repair import push_test
        from real2sim.sim.stability import check_stability
        from real2sim.sim.write import load_model, model_key
        key = model_key(xml_path)
        if key is None or key in self._runs:
            return
        try:  # loaded here: the model memo of sim/write.py is not for two threads
            model = load_model(xml_path)
        except SimulationError:
            return  # the settle check raises the same error in order
        # each check changes its own copy (the defaults check its options); one load, one digest
        models = (copy.copy(model) if self.cfg.default_options else None,
                  copy.copy(model) if self.cfg.push_test else None)
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="real2sim-checks")
        default = None if models[0] is None else self._pool.submit(
            check_stability, xml_path, self.cfg, "default", None, models[0])
        push = None if models[1] is None else self._pool.submit(
            push_test, xml_path, self.cfg, models[1])
        self._runs[key] = (default, push)

    def _started(self, xml_path: str | Path, which: int) -> Future | None:
        from real2sim.sim.write import model_key
        key = model_key(xml_path)
        return None if key is None else self._runs.get(key, (None, None))[which]

    def default_options(self, xml_path: str | Path) -> StabilityReport:
        """check_stability(xml_path, cfg, options="default")."""
        future = self._started(xml_path, 0)
        if future is None:
            from real2sim.sim.stability import check_stability
            return check_stability(xml_path, self.cfg, options="default")
        return future.result()

    def push(self, xml_path: str | Path) -> dict:
        """push_test(xml_path, cfg)."""
        future = self._started(xml_path, 1)
        if future is None:
            from real2sim.sim.repair import push_test
            return push_test(xml_path, self.cfg)
        return future.result()

    def close(self) -> None:
        """Drop the checks not started; wait for the one running (at most one settle)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
