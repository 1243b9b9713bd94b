"""Tests of real2sim.io.atomic: output folders and files appear whole or not at all."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from real2sim.errors import OutputError
from real2sim.io import atomic
from real2sim.io.atomic import (TerminatedError, atomic_output_dir, atomic_write_bytes,
                                clean_stale_temps)


def make_old_output(target: Path) -> None:
    target.mkdir()
    (target / "scene.xml").write_text("old")
    (target / "only_old.txt").write_text("x")


def leftovers(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith("."))


def dead_pid() -> int:
    """A pid above the kernel's maximum, so certainly not a live process."""
    try:
        return int(Path("/proc/sys/kernel/pid_max").read_text()) + 1
    except OSError:
        return 99_999_999


@pytest.fixture(params=[True, False], ids=["exchange", "two-renames"])
def swap_mode(request, monkeypatch):
    """Run a test with the atomic renameat2 swap and with the portable fallback."""
    if not request.param:
        monkeypatch.setattr(atomic, "_exchange_paths", lambda a, b: False)
    return request.param


def test_success_creates_target_and_leaves_no_temp(tmp_path):
    target = tmp_path / "out"
    with atomic_output_dir(target, overwrite=False) as tmp:
        assert tmp.parent == tmp_path and tmp.name == f".out.tmp-{os.getpid()}"
        (tmp / "scene.xml").write_text("new")
        assert not target.exists()  # nothing visible before the block ends
    assert (target / "scene.xml").read_text() == "new"
    assert leftovers(tmp_path) == []


def test_parent_folders_are_created(tmp_path):
    with atomic_output_dir(tmp_path / "a" / "b" / "out", overwrite=False) as tmp:
        (tmp / "f").write_text("1")
    assert (tmp_path / "a" / "b" / "out" / "f").is_file()


def test_existing_target_is_refused_without_overwrite(tmp_path):
    make_old_output(tmp_path / "out")
    with pytest.raises(OutputError, match="out exists; pass --overwrite to replace it") as info:
        with atomic_output_dir(tmp_path / "out", overwrite=False):
            pytest.fail("the block must not run")
    assert info.value.exit_code == 10
    assert (tmp_path / "out" / "scene.xml").read_text() == "old"


def test_target_that_is_a_file_is_refused(tmp_path):
    (tmp_path / "out").write_text("a file")
    with pytest.raises(OutputError, match="is a file, not a folder"):
        with atomic_output_dir(tmp_path / "out", overwrite=True):
            pass


def test_overwrite_replaces_the_whole_folder(tmp_path, swap_mode):
    make_old_output(tmp_path / "out")
    with atomic_output_dir(tmp_path / "out", overwrite=True) as tmp:
        (tmp / "scene.xml").write_text("new")
    assert (tmp_path / "out" / "scene.xml").read_text() == "new"
    assert not (tmp_path / "out" / "only_old.txt").exists()
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("error", [RuntimeError("boom"), KeyboardInterrupt(), SystemExit(2)])
def test_exception_inside_keeps_previous_output(tmp_path, error):
    make_old_output(tmp_path / "out")
    with pytest.raises(type(error)):
        with atomic_output_dir(tmp_path / "out", overwrite=True) as tmp:
            (tmp / "scene.xml").write_text("half")
            raise error
    assert (tmp_path / "out" / "scene.xml").read_text() == "old"
    assert leftovers(tmp_path) == []


def test_sigterm_inside_cleans_up_and_restores_handler(tmp_path):
    make_old_output(tmp_path / "out")
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(TerminatedError):
        with atomic_output_dir(tmp_path / "out", overwrite=True) as tmp:
            (tmp / "scene.xml").write_text("half")
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(1000):  # the handler runs between bytecodes
                pass
    assert (tmp_path / "out" / "scene.xml").read_text() == "old"
    assert leftovers(tmp_path) == []
    assert signal.getsignal(signal.SIGTERM) is before


def test_signal_during_swap_is_deferred_until_the_swap_is_done(tmp_path, monkeypatch, swap_mode):
    make_old_output(tmp_path / "out")
    real_commit = atomic._commit

    def commit_with_signal(tmp, target):
        os.kill(os.getpid(), signal.SIGTERM)
        real_commit(tmp, target)

    monkeypatch.setattr(atomic, "_commit", commit_with_signal)
    with pytest.raises(TerminatedError):
        with atomic_output_dir(tmp_path / "out", overwrite=True) as tmp:
            (tmp / "scene.xml").write_text("new")
    assert (tmp_path / "out" / "scene.xml").read_text() == "new"  # complete new output
    assert leftovers(tmp_path) == []


def test_failed_second_rename_puts_old_output_back(tmp_path, monkeypatch):
    monkeypatch.setattr(atomic, "_exchange_paths", lambda a, b: False)
    make_old_output(tmp_path / "out")
    real_rename = os.rename

    def flaky_rename(src, dst):
        if ".tmp-" in str(src):
            raise OSError(28, "No space left on device")
        real_rename(src, dst)

    monkeypatch.setattr(atomic.os, "rename", flaky_rename)
    with pytest.raises(OutputError, match="cannot move the finished output into place"):
        with atomic_output_dir(tmp_path / "out", overwrite=True) as tmp:
            (tmp / "scene.xml").write_text("new")
    assert (tmp_path / "out" / "scene.xml").read_text() == "old"
    assert leftovers(tmp_path) == []


def test_works_outside_the_main_thread(tmp_path):
    errors = []

    def build():
        try:
            with atomic_output_dir(tmp_path / "out", overwrite=False) as tmp:
                (tmp / "f").write_text("1")
        except Exception as exc:  # reported to the main thread below
            errors.append(exc)

    worker = threading.Thread(target=build)
    worker.start()
    worker.join()
    assert errors == [] and (tmp_path / "out" / "f").is_file()


def test_clean_stale_temps_removes_dead_and_restores_backup(tmp_path):
    pid = dead_pid()
    (tmp_path / f".out.tmp-{pid}").mkdir()
    (tmp_path / f".x.json.tmp-{pid}.3").write_text("partial")
    (tmp_path / f".out.old-{pid}").mkdir()
    (tmp_path / f".out.old-{pid}" / "scene.xml").write_text("old")
    (tmp_path / f".mine.tmp-{os.getpid()}").mkdir()  # our own: left alone
    (tmp_path / ".unrelated").mkdir()
    handled = clean_stale_temps(tmp_path)
    assert len(handled) == 3
    assert (tmp_path / "out" / "scene.xml").read_text() == "old"
    assert leftovers(tmp_path) == [f".mine.tmp-{os.getpid()}", ".unrelated"]


def test_atomic_output_dir_recovers_a_crashed_swap_first(tmp_path):
    (tmp_path / f".out.old-{dead_pid()}").mkdir()
    with pytest.raises(OutputError, match="exists; pass --overwrite"):
        with atomic_output_dir(tmp_path / "out", overwrite=False):
            pass
    assert (tmp_path / "out").is_dir()


def test_atomic_write_bytes(tmp_path):
    atomic_write_bytes(tmp_path / "a.bin", b"\x00\x01")
    atomic_write_bytes(tmp_path / "a.bin", b"\x02" * 100_000)
    assert (tmp_path / "a.bin").read_bytes() == b"\x02" * 100_000
    atomic_write_bytes(tmp_path / "b.json", '{"k": "\u00e9"}\n'.encode("utf-8"))
    assert (tmp_path / "b.json").read_text(encoding="utf-8") == '{"k": "\u00e9"}\n'
    assert leftovers(tmp_path) == []


def test_atomic_write_failure_keeps_old_content(tmp_path, monkeypatch):
    (tmp_path / "c.json").write_text("old")

    def failing_fsync(fd):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(atomic.os, "fsync", failing_fsync)
    with pytest.raises(OutputError, match="c.json: cannot write file"):
        atomic_write_bytes(tmp_path / "c.json", b"new")
    assert (tmp_path / "c.json").read_text() == "old"
    assert leftovers(tmp_path) == []


def test_atomic_write_into_missing_folder(tmp_path):
    with pytest.raises(OutputError, match="check that the folder exists"):
        atomic_write_bytes(tmp_path / "missing" / "f.bin", b"1")


def test_sigterm_from_outside_leaves_old_output_and_no_temp(tmp_path):
    make_old_output(tmp_path / "out")
    script = (
        "import sys, time\n"
        "from real2sim.io.atomic import atomic_output_dir\n"
        "with atomic_output_dir(sys.argv[1], overwrite=True) as tmp:\n"
        "    (tmp / 'scene.xml').write_text('half')\n"
        "    print('ready', flush=True)\n"
        "    time.sleep(60)\n")
    child = subprocess.Popen([sys.executable, "-c", script, str(tmp_path / "out")],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == "ready"
        assert (tmp_path / f".out.tmp-{child.pid}" / "scene.xml").is_file()
        child.send_signal(signal.SIGTERM)
        _, stderr = child.communicate(timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
    assert "TerminatedError" in stderr and child.returncode != 0
    assert (tmp_path / "out" / "scene.xml").read_text() == "old"
    assert leftovers(tmp_path) == []
