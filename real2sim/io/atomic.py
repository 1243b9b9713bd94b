"""Writing outputs so that an interruption never leaves a half-written result.

Files: written to a temp file in the same folder, fsynced, then `os.replace`d over the target.
Folders: built in a temp folder beside the target and swapped into place at the end. On Linux
the swap is one atomic `renameat2(RENAME_EXCHANGE)`; elsewhere the old folder is renamed to
a backup first, and `clean_stale_temps` puts a backup back if a crash hit between the renames.
Temp names: `.NAME.tmp-PID` (and `.NAME.tmp-PID.N` for files), backups `.NAME.old-PID`.
"""
from __future__ import annotations

import contextlib
import ctypes
import itertools
import os
import re
import shutil
import signal
import threading
from collections.abc import Iterator
from pathlib import Path

from real2sim.errors import OutputError

_TEMP_NAME = re.compile(r"^\.(?P<name>.+)\.(?P<kind>tmp|old)-(?P<pid>\d+)(?:\.\d+)?$")
_file_counter = itertools.count()


class TerminatedError(KeyboardInterrupt):
    """SIGTERM arrived inside `atomic_output_dir`; handled like Ctrl-C (exit code 130, as Ctrl-C)."""


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # exists, owned by someone else
    return True


def _fsync_dir(folder: Path) -> None:
    """Make renames inside `folder` durable (a no-op where folders cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _exchange_paths(a: Path, b: Path) -> bool:
    """Atomically swap two existing paths with Linux renameat2; False where unsupported."""
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    return False  # e.g. EINVAL on file systems without exchange support


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


def clean_stale_temps(parent: str | Path, name: str | None = None) -> list[Path]:
    """Remove temp folders/files of dead processes in `parent` (only those named `name` if
    given); a backup whose target is missing is renamed back instead. Returns the paths
    removed or restored."""
    parent = Path(parent)
    if not parent.is_dir():
        return []
    handled = []
    for entry in sorted(parent.iterdir()):
        match = _TEMP_NAME.match(entry.name)
        if not match or (name is not None and match["name"] != name):
            continue
        pid = int(match["pid"])
        if pid == os.getpid() or _pid_alive(pid):
            continue
        target = parent / match["name"]
        if match["kind"] == "old" and not target.exists():
            os.rename(entry, target)  # the crash hit between the two renames: old is complete
        else:
            _remove(entry)
        handled.append(entry)
    return handled


@contextlib.contextmanager
def _signals_as_interrupts(defer: list[int] | None = None) -> Iterator[None]:
    """Inside the block SIGTERM raises TerminatedError; with `defer` given, SIGTERM and SIGINT
    are recorded there instead and the caller re-raises them. Main thread only."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def on_signal(signum, frame):
        if defer is not None:
            defer.append(signum)
        elif signum == signal.SIGTERM:
            raise TerminatedError(f"terminated by signal {signum}")
        else:
            raise KeyboardInterrupt

    watched = [signal.SIGTERM] + ([signal.SIGINT] if defer is not None else [])
    previous = {sig: signal.signal(sig, on_signal) for sig in watched}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _commit(tmp: Path, target: Path) -> None:
    """Move the finished `tmp` folder to `target`, replacing an old one; never leaves the
    target missing after a Python-level interruption."""
    parent = target.parent
    if not target.exists():
        os.rename(tmp, target)
    elif _exchange_paths(tmp, target):
        _remove(tmp)  # tmp now holds the old output
    else:
        backup = parent / f".{target.name}.old-{os.getpid()}"
        _remove(backup)
        os.rename(target, backup)
        try:
            os.rename(tmp, target)
        except BaseException:
            os.rename(backup, target)
            raise
        _remove(backup)
    _fsync_dir(parent)


@contextlib.contextmanager
def atomic_output_dir(target: str | Path, overwrite: bool) -> Iterator[Path]:
    """Yield a fresh temp folder beside `target`; on success it becomes `target`.

    Refuses (OutputError) when `target` exists and `overwrite` is False. On any exception,
    Ctrl-C or SIGTERM (raised as TerminatedError, a KeyboardInterrupt) inside the block the
    temp folder is removed, the previous `target` is left untouched and the exception
    propagates. The final swap is shielded from SIGINT/SIGTERM, which are re-raised after it.
    """
    target = Path(target)
    parent = target.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
        clean_stale_temps(parent, target.name)
    except OSError as exc:
        raise OutputError(f"{parent}: cannot create or use the output's parent folder "
                          f"({exc.strerror}); choose another --out") from None
    if target.exists() and not target.is_dir():
        raise OutputError(f"{target} exists and is a file, not a folder; remove it or choose "
                          "another --out")
    if target.exists() and not overwrite:
        raise OutputError(f"{target} exists; pass --overwrite to replace it")
    tmp = parent / f".{target.name}.tmp-{os.getpid()}"
    try:
        _remove(tmp)
        tmp.mkdir()
    except OSError as exc:
        raise OutputError(f"{tmp}: cannot create a temp folder beside {target} "
                          f"({exc.strerror}); check permissions or choose another --out") from None
    try:
        with _signals_as_interrupts():
            yield tmp
        pending: list[int] = []
        with _signals_as_interrupts(defer=pending):
            try:
                _commit(tmp, target)
            except OSError as exc:
                raise OutputError(f"{target}: cannot move the finished output into place "
                                  f"({exc.strerror}); it is still in {tmp}") from None
        if pending:
            exc = (TerminatedError(f"terminated by signal {signal.SIGTERM}")
                   if signal.SIGTERM in pending else KeyboardInterrupt())
            exc.output_complete = str(target)  # the CLI must not claim nothing changed
            raise exc
    except BaseException:
        _remove(tmp)
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write `data` to `path` via a fsynced temp file in the same folder and os.replace, so a
    reader sees the old or the new content, never a partial file."""
    path = Path(path)
    tmp = path.parent / f".{path.name}.tmp-{os.getpid()}.{next(_file_counter)}"
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view):]
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise OutputError(f"{path}: cannot write file ({exc.strerror}); check that the folder "
                          "exists and is writable") from None
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    _fsync_dir(path.parent)
