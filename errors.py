"""The project's one error base class, and the folder lock every writer takes.

Every error a user can cause or fix derives from :class:`BindeltaError`; the command line
turns it into one line (``error: ...``) and its ``exit_code``: 2 for bad input (the
default), 1 for a failure of the work itself (a training run that diverged, a lock held
by another writer). Anything else that escapes is a bug and keeps its traceback.
"""
from __future__ import annotations

import os
import socket
from pathlib import Path


class BindeltaError(Exception):
    """Something the user can fix, said in one line (what is wrong and what to do)."""

    exit_code = 2


class BindeltaFailure(BindeltaError):
    """The work could not be completed (exit code 1); what was kept is said."""

    exit_code = 1


class LockError(BindeltaFailure):
    """Another process is writing the same folder."""


LOCK_NAME = ".bindelta.lock"


class FolderLock:
    """An exclusive lock on an output folder (``FOLDER/.bindelta.lock``), held while a
    command writes there.

    The lock is an OS advisory lock (``fcntl.flock``) on that file, so it is released when
    its holder exits however it ends (kill -9 included): a lock left by a dead process is
    simply taken over. The file names the holder (pid, host, command) for the one-line
    message a second writer gets. Reentrant within a process (nested writers of the
    same folder share it).
    """

    _held: dict[str, list] = {}

    def __init__(self, folder: str | Path, what: str = "bindelta"):
        self.folder = Path(folder)
        self.what = what
        self._fd = None

    def __enter__(self) -> "FolderLock":
        import fcntl

        key = str(self.folder.resolve())
        if key in FolderLock._held:
            FolderLock._held[key][1] += 1
            return self
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.folder / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
        except FileExistsError:
            raise BindeltaError(f"{self.folder}: exists and is not a folder; give a folder for the output") from None
        except NotADirectoryError:
            raise BindeltaError(f"{self.folder}: a parent of it is a file, not a folder; give another output") from None
        except PermissionError:
            raise BindeltaError(f"{self.folder}: not writable (permission denied); give a folder you can write") from None
        except OSError as exc:
            raise BindeltaError(f"{self.folder}: cannot write there ({exc.strerror}); give another output") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 512, 0).decode("utf-8", "replace").strip() or "another process"
            os.close(fd)
            raise LockError(f"{self.folder} is being written by {holder}; wait for it to finish or stop it, "
                            f"or use another output folder") from None
        os.ftruncate(fd, 0)
        import sys

        os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()} ({self.what}: {' '.join(sys.argv[:3])})\n"
                  .encode(), 0)
        FolderLock._held[key] = [fd, 1]
        self._fd = fd
        return self

    def __exit__(self, *exc) -> None:
        import fcntl

        key = str(self.folder.resolve())
        entry = FolderLock._held.get(key)
        if entry is None:
            return
        entry[1] -= 1
        if entry[1] == 0:
            del FolderLock._held[key]
            fcntl.flock(entry[0], fcntl.LOCK_UN)
            os.close(entry[0])
