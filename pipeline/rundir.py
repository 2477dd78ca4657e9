"""The run dir: made writable up front, locked while a run works in it, cleaned of dead writers' temporary files.

Two ``swingopt`` runs into one ``hydra.run.dir`` would otherwise overwrite each other's
artefacts and delete each other's in-progress files. :class:`RunDirLock` takes an
exclusive ``fcntl`` lock on ``<run_dir>/.swingopt.lock`` for the whole run; a second run
refuses at once with a message naming the holder's pid. A temporary file
(``.<name>.tmp-<pid>``) is removed only when the process that writes it is gone.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
from pathlib import Path
from types import TracebackType
from typing import IO

from swingopt.pipeline.atomic import TMP_MARK
from swingopt.pipeline.errors import ConfigError

LOCK_NAME = ".swingopt.lock"


def prepare_run_dir(run_dir: Path) -> Path:
    """Create ``run_dir`` and check that it is writable.

    Raises:
        ConfigError: naming ``hydra.run.dir``: a parent is a file, or the folder cannot be written.
    """
    run_dir = Path(run_dir)
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise ConfigError("hydra.run.dir", str(run_dir), "a folder path (a part of it is a file)") from None
    except OSError as e:
        raise ConfigError("hydra.run.dir", str(run_dir), "a folder you can create", e.strerror or str(e)) from None
    if not os.access(run_dir, os.W_OK | os.X_OK):
        raise ConfigError("hydra.run.dir", str(run_dir), "a writable folder", "permission denied")
    return run_dir


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_dead_tmp(folder: Path) -> list[Path]:
    """Delete the temporary files in ``folder`` whose writer process is gone; return what was removed."""
    removed = []
    for p in Path(folder).glob(f".*{TMP_MARK}*"):
        pid_text = p.name.rsplit(TMP_MARK, 1)[-1]
        if pid_text.isdigit() and _alive(int(pid_text)):
            continue
        with contextlib.suppress(FileNotFoundError):
            p.unlink()
            removed.append(p)
    return removed


class RunDirLock:
    """Exclusive lock of a run dir for the duration of a ``with`` block.

    Raises (on enter):
        ConfigError: naming ``hydra.run.dir``: another run holds the lock (its pid is given).
    """

    def __init__(self, run_dir: Path) -> None:
        self.path = Path(run_dir) / LOCK_NAME
        self._file: IO[str] | None = None

    def __enter__(self) -> RunDirLock:
        f = open(self.path, "a+", encoding="utf-8")
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            f.seek(0)
            holder = f.read().strip() or "unknown"
            f.close()
            if e.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise ConfigError("hydra.run.dir", str(self.path.parent), "a run dir no other swingopt run is using",
                                  f"in use by the run of pid {holder}; wait for it to end or choose another hydra.run.dir") from None
            raise
        f.seek(0)
        f.truncate()
        f.write(str(os.getpid()))
        f.flush()
        self._file = f
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        if self._file is not None:
            fcntl.flock(self._file.fileno(), fcntl.LOCK_UN)
            self._file.close()
            self._file = None
