"""Ray's life cycle around a batch: a batch that starts Ray shuts it down (also when it is
interrupted), a real Ctrl-C of `real2sim batch` (Ray or the pool) exits 130 with one line,
keeps every finished scene and leaves no worker process behind, and a plain `real2sim build`
never imports ray."""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil
import pytest

from real2sim.batch.inputs import discover_captures
from real2sim.batch.job import read_complete_scene
from real2sim.batch.runner import BatchOptions, run_batch

CLI = [sys.executable, "-c", "from real2sim_cli.main import run; run()"]


@pytest.fixture(autouse=True)
def no_ray_running():
    import ray
    assert not ray.is_initialized()
    yield
    assert not ray.is_initialized()


def _assert_only_complete_scenes(out: Path) -> list[str]:
    """Every visible folder of OUT is a complete scene; returns their names."""
    folders = sorted(p.name for p in out.iterdir() if p.is_dir() and not p.name.startswith("."))
    assert all(read_complete_scene(out / name) is not None for name in folders), folders
    return folders


def test_an_interrupted_batch_shuts_down_the_ray_it_started(tmp_path, make_capture, small_cfg,
                                                            monkeypatch):
    monkeypatch.setenv("REAL2SIM_CACHE_DIR", str(tmp_path / "cache"))
    make_capture(tmp_path / "in" / "a_bad", corrupt=True)  # fails in a fraction of a second
    for name in ("b", "c"):
        make_capture(tmp_path / "in" / name)
    out = tmp_path / "out"

    def interrupt(record: dict) -> None:
        raise KeyboardInterrupt  # as Ctrl-C would, in the middle of the batch

    with pytest.raises(KeyboardInterrupt):
        run_batch(discover_captures(tmp_path / "in"), out, small_cfg, BatchOptions(workers=2),
                  on_record=interrupt)
    import ray
    assert not ray.is_initialized()
    document = json.loads((out / "batch.json").read_text())
    assert document["summary"]["interrupted"] is True
    listed = [c["name"] for c in document["captures"]]
    assert listed  # at least the record the interruption came after (a_bad's, nearly always)
    assert all(c["exit_code"] == 3 for c in document["captures"] if c["status"] == "failed")
    # b may have been cancelled mid-build: then there is no b folder, never half of one; a
    # scene completed just before the cancel is listed all the same (resume:
    # test_batch_runner.py).
    assert set(_assert_only_complete_scenes(out)) <= set(listed)


def _wait_for(condition, what: str, limit_s: float = 300.0) -> None:
    # A guard against a hang, not a timing assertion.
    deadline = time.monotonic() + limit_s
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"gave up waiting for {what}")
        time.sleep(0.2)


def _default_sigint() -> None:
    # A test run started in the background (`make test &`, nohup) inherits SIGINT ignored,
    # and a Python started with SIGINT ignored never raises KeyboardInterrupt: the batch
    # would finish and exit 0. Ctrl-C in a terminal is what is tested.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize("backend", ["ray", "processes"])
def test_ctrl_c_keeps_finished_scenes_and_leaves_no_worker_process(tmp_path, make_capture,
                                                                   small_config, backend):
    for name in ("a", "b", "c", "d", "e", "f"):
        make_capture(tmp_path / "in" / name)
    out = tmp_path / "out"
    env = {**os.environ, "REAL2SIM_CACHE_DIR": str(tmp_path / "cache")}
    process = subprocess.Popen(
        [*CLI, "batch", str(tmp_path / "in"), "--out", str(out), "--fast", "--config",
         str(small_config), "--workers", "1", "--backend", backend, "--quiet"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=_default_sigint)
    try:
        _wait_for(lambda: (out / "a").is_dir() or process.poll() is not None, "scene a")
        children = psutil.Process(process.pid).children(recursive=True)  # Ray's or the pool's
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130, stderr
    assert "interrupted" in stderr and "rerun the same command" in stderr
    assert "Traceback" not in stderr
    assert children, "the batch started no worker processes"
    _, alive = psutil.wait_procs(children, timeout=30)
    assert not alive, [p.info for p in alive]
    finished = _assert_only_complete_scenes(out)
    assert "a" in finished and len(finished) < 6
    document = json.loads((out / "batch.json").read_text())
    assert document["summary"]["interrupted"] is True
    assert [c["name"] for c in document["captures"] if c["status"] == "ok"] == finished


def test_a_plain_build_does_not_import_ray(tmp_path, make_capture, small_config):
    capture = make_capture(tmp_path / "in")
    probe = ("import sys\n"
             "from real2sim_cli.main import run\n"
             "try:\n    run()\nexcept SystemExit as exc:\n    code = exc.code\n"
             "print('RAY' if 'ray' in sys.modules else 'NO_RAY', code)\n")
    result = subprocess.run(
        [sys.executable, "-c", probe, "build", str(capture / "color.png"),
         str(capture / "depth.png"), "--out", str(tmp_path / "out"), "--fast", "--config",
         str(small_config), "--quiet"],
        env={**os.environ, "REAL2SIM_CACHE_DIR": str(tmp_path / "cache")},
        capture_output=True, text=True, timeout=300)
    assert result.stdout.split()[-2:] == ["NO_RAY", "0"], result.stdout + result.stderr


def test_an_address_ray_cannot_use_is_one_config_error(tmp_path, make_capture, small_cfg):
    from real2sim.errors import ConfigError
    make_capture(tmp_path / "in" / "a")
    with pytest.raises(ConfigError, match="--address bogus: cannot connect to Ray"):
        run_batch(discover_captures(tmp_path / "in"), tmp_path / "out", small_cfg,
                  BatchOptions(address="bogus"))
    assert not (tmp_path / "out" / "a").exists()


def _free_port() -> int:
    import socket
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.mark.slow
def test_a_batch_runs_on_an_existing_cluster_through_the_ray_client(tmp_path, make_capture,
                                                                     small_config):
    # A head node started as a user would (`ray start --head`), reached with ray://. The
    # client port must lie outside Ray's default worker ports (10002-19999).
    ray_cli = str(Path(sys.executable).with_name("ray"))
    gcs, client = _free_port(), 23000 + _free_port() % 1000
    # Ray's session folder holds unix sockets, whose paths may not exceed 107 bytes: not
    # under pytest's long tmp_path.
    ray_tmp = tempfile.mkdtemp(prefix="r2s_ray_", dir="/tmp")
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", "RAY_TMPDIR": ray_tmp}
    subprocess.run([ray_cli, "start", "--head", "--port", str(gcs), "--ray-client-server-port",
                    str(client), "--num-cpus", "1", "--include-dashboard", "false"],
                   env=env, check=True, capture_output=True, timeout=120)
    try:
        for name in ("a", "b"):
            make_capture(tmp_path / "in" / name)
        result = subprocess.run(
            [*CLI, "batch", str(tmp_path / "in"), "--out", str(tmp_path / "out"), "--address",
             f"ray://127.0.0.1:{client}", "--fast", "--config", str(small_config)],
            env={**env, "REAL2SIM_CACHE_DIR": str(tmp_path / "cache")}, capture_output=True,
            text=True, timeout=300)
        assert result.returncode == 0, result.stdout + result.stderr
        document = json.loads((tmp_path / "out" / "batch.json").read_text())
        assert [(c["name"], c["status"]) for c in document["captures"]] == [("a", "ok"),
                                                                              ("b", "ok")]
        assert _assert_only_complete_scenes(tmp_path / "out") == ["a", "b"]
    finally:
        subprocess.run([ray_cli, "stop", "--force"], env=env, capture_output=True, timeout=120)
        shutil.rmtree(ray_tmp, ignore_errors=True)


def test_a_ray_client_connection_is_tried_again_after_a_server_start_failure(monkeypatch):
    # a head node started moments ago can fail to start the client server once (see
    # batch/runner._init_ray); a fake Ray stands in for it
    import types

    import real2sim.batch.runner as runner
    from real2sim.errors import ConfigError

    calls = []

    def init(address=None, **_):
        calls.append(address)
        if len(calls) == 1:
            raise RuntimeError("Starting Ray client server failed")

    fake = types.SimpleNamespace(init=init, shutdown=lambda: calls.append("shutdown"))
    monkeypatch.setitem(sys.modules, "ray", fake)
    monkeypatch.setattr(runner, "CLIENT_RETRY_WAIT_S", 0.0)
    assert runner._init_ray("ray://127.0.0.1:1", None) is fake
    assert calls == ["ray://127.0.0.1:1", "shutdown", "ray://127.0.0.1:1"]

    def never(address=None, **_):
        calls.append(address)
        raise ConnectionError("no server")

    fake.init, calls[:] = never, []
    with pytest.raises(ConfigError, match="cannot connect to Ray"):
        runner._init_ray("ray://127.0.0.1:1", None)
    assert calls.count("ray://127.0.0.1:1") == runner.CLIENT_CONNECT_TRIES
    calls[:] = []
    with pytest.raises(ConfigError):
        runner._init_ray("127.0.0.1:1", None)  # not ray://: one try
    assert calls == ["127.0.0.1:1"]
