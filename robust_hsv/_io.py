"""Atomic file writes: a file is either its old self or complete, never half-written."""

import os
import tempfile
from pathlib import Path
from robust_hsv.errors import InputError
import fnmatch
import shutil

__all__ = ["atomic_write_text", "atomic_write_bytes", "atomic_savefig", "read_text", "RunFolder", "shipped_folder"]


def read_text(path, fail):
    """A text file's contents (UTF-8; a leading byte-order mark is accepted and dropped).

    Every way reading can fail becomes ``fail(problem)``, an exception the caller builds from one
    line that says what was wrong: "no such file", "is a folder, not a file", "cannot be read:
    Permission denied", "is not UTF-8 text (...)". The caller's exception names the file.
    """
    path = Path(path)
    if path.is_dir():
        raise fail("is a folder, not a file")
    try:
        return path.read_bytes().decode("utf-8-sig")
    except FileNotFoundError:
        raise fail("no such file") from None
    except UnicodeDecodeError as exc:
        raise fail(f"is not UTF-8 text (byte {exc.start}: {exc.reason}); save it as UTF-8") from None
    except OSError as exc:
        raise fail(f"cannot be read: {exc.strerror or exc}") from None


def _umask() -> int:
    """The process umask, read without changing it where Linux allows (else set and restored at once)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    old = os.umask(0o022)
    os.umask(old)
    return old


def _plain_open_mode(path: Path) -> int:
    """The mode ``open(path, "w")`` would leave: an existing file keeps its own, a new one 0666 less the umask."""
    try:
        return path.stat().st_mode & 0o7777
    except FileNotFoundError:
        return 0o666 & ~_umask()


def _atomic(path, write):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mode = _plain_open_mode(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, mode)  # mkstemp makes 0600; the file gets the mode a plain open() would give
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def atomic_write_bytes(path, data: bytes):
    """Write ``data`` to ``path`` through a temporary file in the same folder."""
    return _atomic(path, lambda fh: fh.write(data))


def atomic_write_text(path, text: str):
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_savefig(fig, path, **kwargs):
    """Save a matplotlib figure to ``path`` atomically (format from the suffix)."""
    fmt = Path(path).suffix.lstrip(".") or "png"
    return _atomic(path, lambda fh: fig.savefig(fh, format=fmt, **kwargs))


#: What a report folder of ``robust-hsv compare`` may hold: a folder holding anything else is not
#: replaced (it may be the user's own). Older reports without a manifest match these too.
REPORT_PATTERNS = (
    "manifest.json",
    "comparison.csv",
    "comparison.md",
    "timings.csv",
    "findings.csv",
    "*.png",
    "index.html",
)


class RunFolder:
    """A report folder that describes one run: written aside, swapped in whole at the end.

    ``RunFolder(out)`` checks ``out`` before any work (an empty name, a file, a folder holding
    files that no report writes, a place that cannot be written are refused with
    :class:`~robust_hsv.errors.InputError` naming the flag) and makes a hidden staging folder
    beside it. Files are written into :attr:`stage`; :meth:`commit` swaps it in for ``out``
    (an older report in ``out`` goes away whole, so no stale figure survives a narrower run);
    :meth:`discard` (or leaving a ``with`` block through an exception, Ctrl-C included) removes it
    and leaves ``out`` as it was.
    """

    def __init__(self, out, *, flag: str = "--out"):
        if str(out).strip() == "":
            raise InputError(f"{flag} is empty: name a folder for the report (default: ./report)")
        self.out = Path(out)
        self.committed = False
        self._lock = None
        if self.out.exists() and not self.out.is_dir():
            raise InputError(f"{flag} {self.out}: is a file, not a folder; name a folder for the report")
        if self.out.is_dir():
            foreign = sorted(
                p.name
                for p in self.out.iterdir()
                if not p.is_file() or not any(fnmatch.fnmatch(p.name, pat) for pat in REPORT_PATTERNS)
            )
            if foreign:
                raise InputError(
                    f"{flag} {self.out}: holds {', '.join(foreign[:3])}{' ...' if len(foreign) > 3 else ''}, "
                    "which no report writes; the report replaces the folder whole, so name a new or empty folder "
                    "(or a former report folder)"
                )
        try:
            self.out.parent.mkdir(parents=True, exist_ok=True)
            self._lock = _lock(self.out.parent / f".{self.out.name}.lock", flag, self.out)
            self.stage = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.new-", dir=self.out.parent))
        except OSError as exc:
            raise InputError(f"{flag} {self.out}: cannot write there ({exc.strerror or exc})") from None
        os.chmod(self.stage, 0o777 & ~_umask())  # mkdtemp makes 0700; a plain mkdir would not

    def commit(self) -> Path:
        """Swap the staged run in for ``out``; returns ``out``."""
        old = None
        if self.out.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.old-", dir=self.out.parent))
            os.rmdir(old)
            os.replace(self.out, old)
        os.replace(self.stage, self.out)
        self.committed = True
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return self.out

    def discard(self):
        """Remove the staged files; ``out`` is left as it was."""
        if not self.committed:
            shutil.rmtree(self.stage, ignore_errors=True)

    def __enter__(self):
        return self

    def release(self):
        """Let another run write this report (the lock is also released when the process ends, however)."""
        if self._lock is not None:
            self._lock.close()
            self._lock = None

    def __exit__(self, exc_type, exc, tb):
        self.discard()
        self.release()
        return False


def _lock(path: Path, flag, out):
    """An exclusive lock on ``path`` (kept open); InputError when another process holds it.

    flock: the kernel releases it when the holder ends, even by SIGKILL, so a killed run never blocks the
    next one. The lock file is removed when the run releases it (a killed run leaves it, unlocked); a lock
    taken on a file that was removed meanwhile is taken again on the new one. None where the platform has
    no flock.
    """
    try:
        import fcntl  # POSIX only: imported where the lock is taken
    except ImportError:  # not POSIX: no lock
        return None
    for _ in range(5):
        f = open(path, "a+")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            who = f.read().strip()
            f.close()
            raise InputError(
                f"{flag} {out}: another robust-hsv run is writing this report now (lock {path}"
                f"{', process ' + who if who else ''}); wait for it to end or name another folder"
            ) from None
        try:
            same = os.fstat(f.fileno()).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            f.seek(0)
            f.truncate()
            f.write(f"{os.getpid()}\n")
            f.flush()
            return _Lock(f, path)
        f.close()
    raise InputError(f"{flag} {out}: could not take the lock {path} (it keeps being replaced)")


class _Lock:
    def __init__(self, f, path):
        self.f, self.path = f, path

    def close(self):
        try:
            os.unlink(self.path)  # while still holding it: a run that opens it now sees a removed file and retries
        except FileNotFoundError:
            pass
        self.f.close()


def shipped_folder(name: str) -> Path:
    """A top-level data folder of the project (``plants`` or ``designs``): the checkout's, else the wheel's copy."""
    package = Path(__file__).resolve().parent  # robust_hsv/
    checkout = package.parent / name
    if checkout.is_dir() and (package.parent / "pyproject.toml").is_file():
        return checkout
    return package / f"_{name}"
