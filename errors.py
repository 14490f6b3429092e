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


class WriteFailure(BindeltaFailure):
    """The machine refused a write (a full disk, a read-only folder): one line, exit 1, and
    no half-written file left behind."""


#: the errors of a machine's limits rather than of bindelta: said in one line
LIMIT_ERRNOS = {28, 30, 13, 122, 40}  # ENOSPC, EROFS, EACCES, EDQUOT, ELOOP


def remove_quietly(path: Path) -> None:
    """Delete a temporary file a refused write left, if the machine lets us."""
    try:
        Path(path).unlink(missing_ok=True)
    except OSError:
        pass


def write_failure(path, exc: OSError, kept: str = "") -> WriteFailure:
    """The one line for a write the machine refused."""
    return WriteFailure(f"{path}: cannot write it ({exc.strerror or exc}); free space or give a writable folder"
                        + (f"; {kept}" if kept else ""))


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

        try:
            key = str(self.folder.resolve())
        except (RuntimeError, OSError):  # a symlink loop on the way
            raise BindeltaError(f"{self.folder}: a symlink loop (it or a folder above it leads back to itself); "
                                f"give another output") from None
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


# --------------------------------------------------------------------------- #
# sizes checked before the work starts
# --------------------------------------------------------------------------- #
class TooBigError(BindeltaError):
    """A job that cannot fit this machine's memory or disk, said before it starts (exit 2)."""


def free_disk_bytes(path: str | Path) -> int | None:
    """Free bytes on the file system that holds ``path`` (or its nearest existing parent);
    None where it reports no size at all (/proc and other pseudo file systems: the write
    itself will say what is wrong)."""
    import shutil

    p = Path(path).absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    usage = shutil.disk_usage(p)
    return usage.free if usage.total else None


def available_memory_bytes() -> int:
    """Memory available to a new job: MemAvailable of /proc/meminfo, else the physical memory."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def _size(n: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n / 1e3:.3g} kB"


def check_fits(need: float, have: float | None, what: str, where: str, fix: str) -> None:
    """TooBigError when a job needs more than there is: "WHAT needs at least NEED of WHERE,
    which has HAVE: FIX". ``need`` is a lower bound, so nothing that fits is refused."""
    if have is not None and need > have:
        raise TooBigError(f"{what} needs at least {_size(need)} of {where}, which has {_size(have)}: {fix}")


# --------------------------------------------------------------------------- #
# outputs: never a file of the user's replaced
# --------------------------------------------------------------------------- #
#: the file beside bindelta's single-file outputs that lists them, each with its sha256
OUTPUTS = ".bindelta-outputs.json"
#: the marker of a bindelta CAD library folder (assets/library.py writes it)
LIBRARY_MARKER = ".bindelta-library"


def sha256_of(path: str | Path) -> str:
    """The sha256 (hex) of a file, read in 1 MiB pieces."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _outputs(folder: Path) -> dict:
    import json

    try:
        data = json.loads((folder / OUTPUTS).read_text())
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


def written_by_bindelta(path: str | Path) -> bool:
    """Whether ``path`` is a file bindelta wrote and nobody changed since: listed, with the
    same sha256, in the ``.bindelta-outputs.json`` of its folder."""
    path = Path(path)
    recorded = _outputs(path.parent).get(path.name)
    try:
        return recorded is not None and path.is_file() and sha256_of(path) == recorded
    except OSError:
        return False


def check_output(path: str | Path, option: str, inputs=(), overwrite: bool = False, ours=None) -> Path:
    """Before a command writes the file ``path`` (its ``option``): BindeltaError when it is
    one of ``inputs``, lies inside a CAD library folder, is a folder, or exists and is not
    an unchanged file bindelta wrote (unless ``overwrite``). ``ours``: a test that
    recognises the command's own kind of output (e.g. a report an older bindelta wrote)."""
    path = Path(path)
    for i in inputs:
        if i is not None and Path(i).exists() and path.exists() and os.path.samefile(path, i):
            raise BindeltaError(f"{option} {path} is also an input of this command; give another path for the output")
    for parent in path.absolute().parents:
        if (parent / LIBRARY_MARKER).is_file():
            raise BindeltaError(f"{option} {path} is inside the CAD library {parent}, which bindelta rebuilds; "
                                f"give a path outside it")
    if path.is_dir():
        raise BindeltaError(f"{option} {path}: is a folder; give a file path")
    if path.exists() and not overwrite and not written_by_bindelta(path) and not (ours and ours(path)):
        raise BindeltaError(f"{option} {path}: exists and was not written by bindelta (or was changed since); "
                            f"give another path, or --overwrite to replace it")
    return path


def record_output(path: str | Path) -> None:
    """After writing ``path``: list it, with its sha256, in its folder's ``.bindelta-outputs.json``
    (so that the next run may replace it, and nothing else)."""
    import json

    path = Path(path)
    if not path.is_file():
        return  # nothing was written there this time
    table = _outputs(path.parent)
    table[path.name] = sha256_of(path)
    tmp = path.parent / (OUTPUTS + ".tmp")
    tmp.write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, path.parent / OUTPUTS)
