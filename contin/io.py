"""Files that can be trusted: the one atomic writer, output checks before the work, advisory
locks, partial files of interrupted runs, and validation of contin's HDF5 files on load.

Every file contin writes goes through :func:`atomic_h5`: a temporary file in the same folder,
``fsync``, ``rename`` over the target, ``fsync`` of the folder — a crash or an interrupt leaves
either the old file or the new one, never half of one.  A run's result goes to ``NAME.h5`` when
it finishes; while it runs (and when it is interrupted) it lives in ``NAME.partial.h5``, so an
interrupted run never replaces a complete file (docs/reliability.md).

The lock is ``fcntl.flock`` on ``NAME.lock`` with the holder's PID written inside, rather than the
``filelock`` package, because the second process must name the holder in its one-line error and
``filelock`` does not record who holds a lock; the whole mechanism is a dozen lines of the
standard library (Linux and macOS).
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import time
from typing import Callable, Iterable

import numpy as np

from .errors import InputError

#: the extensions each kind of output accepts (docs/cli.md)
DATA_EXTENSIONS = (".h5",)
FIGURE_EXTENSIONS = (".png", ".pdf", ".svg")

#: kinds of contin HDF5 files, by their ``kind`` attribute
BRANCH_KINDS = ("equilibria", "cycles", "hopf_curve", "fold_curve", "lpc_curve")
FILE_KINDS = BRANCH_KINDS + ("scan", "sweep", "trajectory")


# -- outputs: checked first ------------------------------------------------------------------

def _folder_ok(path: str, option: str) -> str:
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise InputError(f"{option} {path}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"{option} {path}: the folder {folder} is not writable")
    return folder


def check_output(path: str, extensions: Iterable[str] = DATA_EXTENSIONS, *,
                 option: str = "-o", what: str = "output") -> str:
    """``path`` if a file can be written there (folder exists and is writable, the extension fits
    ``extensions``, not a folder, not a ``.partial`` name), else an :class:`InputError` — called
    before any work is done."""
    path = os.fspath(path)
    exts = tuple(extensions)
    if not path or path.endswith(os.sep):
        raise InputError(f"{option} {path!r}: give a file name")
    ext = os.path.splitext(path)[1].lower()
    if ext not in exts:
        raise InputError(f"{option} {path}: {'an' if what[0] in 'aeiou' else 'a'} {what} file "
                         f"must end in "
                         f"{' or '.join(exts)}, not {ext or 'no extension'}")
    if os.path.splitext(os.path.splitext(path)[0])[1] == ".partial":
        raise InputError(f"{option} {path}: .partial{ext} names are kept for interrupted runs; "
                         f"give the final name (the run resumes from {path})")
    _folder_ok(path, option)
    if os.path.isdir(path):
        raise InputError(f"{option} {path}: is a folder, not a file")
    if os.path.exists(path) and not os.access(path, os.W_OK):
        raise InputError(f"{option} {path}: the file exists and is not writable")
    return path


def check_prefix(prefix: str, option: str = "-o") -> str:
    """An output prefix (``analyze``, ``hopf-type`` write several files): its folder must exist
    and be writable, and it must not carry an extension of its own."""
    prefix = os.fspath(prefix)
    if not prefix or prefix.endswith(os.sep) or os.path.isdir(prefix):
        raise InputError(f"{option} {prefix!r}: give a prefix such as out/run1 (files "
                         "out/run1_eq.h5, ...), not a folder")
    ext = os.path.splitext(prefix)[1].lower()
    if ext in DATA_EXTENSIONS + FIGURE_EXTENSIONS:
        raise InputError(f"{option} {prefix}: this command takes a prefix (it writes several "
                         f"files), not a file name; drop the {ext}")
    _folder_ok(prefix, option)
    return prefix


def partial_path(path: str) -> str:
    """``NAME.partial.h5`` for ``NAME.h5``: where a running or interrupted run keeps its work."""
    root, ext = os.path.splitext(os.fspath(path))
    return f"{root}.partial{ext}"


# -- the one atomic writer -------------------------------------------------------------------

def _fsync_dir(folder: str) -> None:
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


@contextlib.contextmanager
def atomic_path(path: str):
    """Yield a temporary path in ``path``'s folder; when the block ends normally, the file is
    flushed to disk and renamed over ``path``; on any exception it is removed and ``path`` is
    untouched."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{os.path.basename(path)}.", suffix=".tmp", dir=folder)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    try:
        os.chmod(tmp, 0o666 & ~umask)  # the permissions of an ordinary new file
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
        _fsync_dir(folder)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def atomic_h5(path: str, fill: Callable) -> str:
    """Write an HDF5 file atomically: ``fill(h5py.File)`` writes its contents."""
    import h5py

    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            fill(f)
    return path


def remove_quietly(path: str) -> None:
    with contextlib.suppress(FileNotFoundError):
        os.remove(path)


# -- locks -----------------------------------------------------------------------------------

def lock_path(path: str) -> str:
    """``NAME.lock`` for ``NAME.h5`` (or for a prefix)."""
    root, ext = os.path.splitext(os.fspath(path))
    return (root if ext in DATA_EXTENSIONS else os.fspath(path)) + ".lock"


class OutputLock:
    """An advisory lock on an output: a second contin writing the same file fails at once (exit 2)
    with the holder's PID.  Use as a context manager."""

    def __init__(self, path: str):
        self.target = os.fspath(path)
        self.path = lock_path(path)
        self.fd: int | None = None

    def acquire(self) -> "OutputLock":
        import fcntl

        for _ in range(20):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                try:
                    pid = os.read(fd, 32).decode(errors="replace").strip() or "unknown"
                finally:
                    os.close(fd)
                raise InputError(f"{self.target} is being written by another contin process "
                                 f"(PID {pid}, lock {self.path}); wait for it to finish or "
                                 "choose another output") from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if not same:  # the holder removed the file between our open and our lock: retry
                os.close(fd)
                continue
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
            self.fd = fd
            return self
        raise InputError(f"{self.target}: could not take the lock {self.path}")

    def release(self) -> None:
        if self.fd is None:
            return
        remove_quietly(self.path)  # removed while held: a waiting process re-checks the inode
        os.close(self.fd)
        self.fd = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()


class RunOutput:
    """Where a run's result goes: ``NAME.partial.h5`` while it runs (written at most every
    ``every`` seconds, and when interrupted), ``NAME.h5`` once it has finished (the partial file
    is then removed).  Holds the output's lock from creation to :meth:`close`.

    ``save(path)`` is the callable that writes the result (e.g. ``branch.save``)."""

    def __init__(self, path: str, every: float = 2.0, lock: bool = True,
                 resuming: bool = False):
        self.path = check_output(path)
        self.partial = partial_path(self.path)
        self.lock = None
        self.every = float(every)
        self._last = time.monotonic()
        self.lock = OutputLock(self.path).acquire() if lock else None
        if os.path.exists(self.partial) and not resuming:
            self.close()
            raise InputError(f"{self.partial} holds an interrupted run: continue it with "
                             "--resume (Python: resume=...), or remove it to start afresh")

    def due(self) -> bool:
        return time.monotonic() - self._last >= self.every

    def checkpoint(self, save: Callable[[str], object]) -> None:
        """Write the work so far to the partial file."""
        save(self.partial)
        self._last = time.monotonic()

    def finish(self, save: Callable[[str], object], interrupted: bool) -> str:
        """Write the result: to the partial file if the run was interrupted, else to ``NAME.h5``
        (replacing an older one) and remove the partial file.  Returns the path written."""
        if interrupted:
            save(self.partial)
            return self.partial
        save(self.path)
        remove_quietly(self.partial)
        return self.path

    def close(self) -> None:
        if self.lock is not None:
            self.lock.release()
            self.lock = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# -- reading: validation -------------------------------------------------------------------

def open_h5(path: str, kinds: Iterable[str] | None = None, *, newest: int | None = None,
            what: str = "contin file"):
    """Open a contin HDF5 file for reading after checking that it exists, is HDF5, has a known
    ``kind`` (one of ``kinds``) and a ``format_version`` this contin reads (``<= newest``).
    Returns the open ``h5py.File``; every failure is one :class:`InputError` line."""
    import h5py

    path = os.fspath(path)
    if not os.path.exists(path):
        raise InputError(f"{path} does not exist")
    if os.path.isdir(path):
        raise InputError(f"{path}: is a folder, not a {what}")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        hint = ("not an HDF5 file" if "signature" in first.lower()
                else "a damaged or truncated HDF5 file")
        raise InputError(f"{path}: {hint}, so not a readable {what} ({first})") from None
    try:
        kind = f.attrs.get("kind")
        kind = kind.decode() if isinstance(kind, bytes) else kind
        if kind is None:
            raise InputError(f"{path}: an HDF5 file, but not one contin wrote (no 'kind' "
                             "attribute)")
        kind = str(kind)
        wanted = tuple(kinds) if kinds is not None else FILE_KINDS
        if kind not in wanted:
            label = "a branch" if kind in BRANCH_KINDS else (f"a {kind}" if kind in FILE_KINDS
                                                            else f"an unknown kind {kind!r}")
            raise InputError(f"{path}: {label} file, but a {what} is needed here "
                             f"(kind {', '.join(wanted)})")
        version = f.attrs.get("format_version", 1)
        try:
            version = int(version)
        except (TypeError, ValueError):
            raise InputError(f"{path}: format_version {version!r} is not a number") from None
        if newest is not None and version > newest:
            raise InputError(f"{path}: written in format {version} by a newer contin "
                             f"({_attr(f, 'contin_version', '?')}); this contin reads up to "
                             f"format {newest}: upgrade contin")
    except BaseException:
        f.close()
        raise
    return f


def _attr(f, name: str, default=None):
    v = f.attrs.get(name, default)
    return v.decode() if isinstance(v, bytes) else v


def json_attr(f, name: str, path: str, default=None):
    """A JSON attribute, with a one-line error when it is missing or not JSON."""
    if name not in f.attrs:
        if default is not None:
            return default
        raise InputError(f"{path}: damaged contin file (attribute {name!r} is missing)")
    try:
        return json.loads(_attr(f, name))
    except (TypeError, ValueError):
        raise InputError(f"{path}: damaged contin file (attribute {name!r} is not valid "
                         "JSON)") from None


@contextlib.contextmanager
def reading(path: str):
    """Turn any failure while reading a file's contents (a truncated dataset, a wrong shape, a
    missing key) into one :class:`InputError` line naming the file."""
    try:
        yield
    except InputError:
        raise
    except (KeyError, OSError, ValueError, TypeError, IndexError, AttributeError) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise InputError(f"{path}: damaged or incomplete contin file ({type(e).__name__}: "
                         f"{msg})") from None


def str_attr(h, name: str, path: str, default=None) -> str:
    """A string attribute, with a one-line error when it is missing (and no default)."""
    if name not in h.attrs:
        if default is not None:
            return default
        raise InputError(f"{path}: damaged contin file (attribute {name!r} is missing)")
    v = h.attrs[name]
    return v.decode() if isinstance(v, bytes) else str(v)


def dataset(h, name: str, path: str, shape: tuple, dtype=float) -> np.ndarray:
    """Dataset ``name`` read whole and checked against ``shape`` (``None``: any length)."""
    if name not in h:
        raise InputError(f"{path}: damaged contin file (dataset {name!r} is missing)")
    a = np.asarray(h[name][()])
    if a.ndim != len(shape) or any(want is not None and got != want
                                   for got, want in zip(a.shape, shape)):
        want = "(" + ", ".join("any" if w is None else str(w) for w in shape) + ")"
        raise InputError(f"{path}: damaged contin file (dataset {name!r} has shape "
                         f"{a.shape}, expected {want})")
    if dtype is float:
        if a.dtype.kind not in "fiub":
            raise InputError(f"{path}: damaged contin file (dataset {name!r} is not numeric)")
        a = a.astype(float)
    return a


def json_list(h, name: str, path: str, length: int | None = None, default=None) -> list:
    """A JSON attribute that must be a list (of ``length`` items)."""
    v = json_attr(h, name, path, default)
    if not isinstance(v, list) or (length is not None and len(v) != length):
        what = "a list" if length is None else f"a list of {length}"
        raise InputError(f"{path}: damaged contin file (attribute {name!r} is not {what})")
    return v
