"""Files that never lie: atomic writes, output-path checks, and a manifest written last.

Every file a ``fode`` command writes goes through this module:

* :func:`atomic_write` (and :func:`write_text`, :func:`write_json`, :func:`save_figure`) writes
  into a temporary file in the target's folder, flushes and fsyncs it, then renames it over the
  final name with :func:`os.replace`. A reader sees the old file or the whole new one, never a
  cut one; a failed or interrupted write leaves no temporary file behind.
* :func:`check_output_dir` and :func:`check_output_file` check a path *before* any work: a
  non-empty name, not a file where a folder is wanted (or the reverse), in a folder that exists
  or can be created, and writable. They raise :class:`OutputPathError` (a ``ValueError``) naming
  the flag.
* :class:`OutputSet` ties the files of one run together. :meth:`OutputSet.begin` removes the
  files an earlier run of the same name left (the names it will write and those the old
  manifest lists) and writes ``<name>.manifest.json`` with ``"complete": false, "status":
  "running"``; every file written while the set is active is recorded; :meth:`OutputSet.finish`
  writes the manifest LAST, listing each file's size and SHA-256, with ``"complete": true``
  only when the run ended normally and every file was written.

How a reader tells a complete set from a partial one: call :func:`check_manifest` on
``<name>.manifest.json`` (or read it: ``complete`` must be true and every listed file must have
its size and SHA-256). A missing manifest, ``"complete": false`` (``status`` "running" after a
kill, "interrupted" after Ctrl-C or SIGTERM, "write-failed" after a full disk, with a
``reason``), or a file that differs from its entry all mean: not this run's complete output.
"""

from __future__ import annotations

import contextlib
import contextvars
import datetime
import hashlib
import json
import os
import signal
import sys
import tempfile
import threading
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

__all__ = [
    "OutputPathError",
    "atomic_write",
    "write_text",
    "write_json",
    "save_figure",
    "announce",
    "check_output_dir",
    "check_output_file",
    "check_png_name",
    "OutputSet",
    "output_set",
    "ManifestCheck",
    "check_manifest",
    "manifest_path",
    "sigterm_as_sigint",
    "signals_held",
    "MANIFEST_SUFFIX",
]

#: the manifest of the output set ``name`` is ``<name>.manifest.json``
MANIFEST_SUFFIX = ".manifest.json"
MANIFEST_FORMAT = "fode-manifest/1"

_active_set: contextvars.ContextVar[OutputSet | None] = contextvars.ContextVar(
    "fode_output_set", default=None
)


class OutputPathError(ValueError):
    """An output path (``--out``, ``--plot``...) that cannot be written; the message names the flag."""


# --------------------------------------------------------------------------- atomic writes
def _fsync_dir(folder: Path) -> None:
    """Make a rename in ``folder`` durable (no-op where folders cannot be opened)."""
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


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike, mode: str = "w", **open_kw: Any) -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path`` for writing; on a clean exit flush, fsync and
    :func:`os.replace` it onto ``path``. On any exception (a full disk, Ctrl-C) the temporary
    file is removed, ``path`` is left as it was and the exception propagates.

    ``mode`` is ``"w"`` (text, UTF-8 unless ``encoding`` is given) or ``"wb"``; ``open_kw`` go to
    :func:`open` (e.g. ``newline=""`` for :mod:`csv`). The parent folder is created if needed.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_write mode must be 'w' or 'wb', got {mode!r}")
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    if mode == "w":
        open_kw.setdefault("encoding", "utf-8")
    fd, tmp_name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    tmp = Path(tmp_name)
    try:
        os.chmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; a plain open() would honour the umask
        with os.fdopen(fd, mode, **open_kw) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    _fsync_dir(target.parent)
    current = _active_set.get()
    if current is not None:
        current.record(target)


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    with atomic_write(path, "w") as fh:
        fh.write(text)
    return Path(path)


def write_json(path: str | os.PathLike, data: Any, **dump_kw: Any) -> Path:
    """Write ``data`` as JSON to ``path`` atomically (``dump_kw`` go to :func:`json.dumps`,
    e.g. ``indent=1``, ``allow_nan=False``); returns the path. The text is built before the
    file is opened, so a value that cannot be encoded leaves ``path`` untouched."""
    return write_text(path, json.dumps(data, **dump_kw))


#: file suffix -> matplotlib format, for figures saved through a file object
_FIGURE_FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg", ".jpg": "jpg", ".jpeg": "jpeg", ".eps": "eps"}


def save_figure(fig: Any, path: str | os.PathLike, **savefig_kw: Any) -> Path:
    """``fig.savefig`` into ``path`` atomically (format from the suffix; PNG otherwise)."""
    target = Path(path)
    fmt = savefig_kw.pop("format", None) or _FIGURE_FORMATS.get(target.suffix.lower(), "png")
    with atomic_write(target, "wb") as fh:
        fig.savefig(fh, format=fmt, **savefig_kw)
    return target


def announce(command: str, paths: Iterable[str | os.PathLike], json_mode: bool = False) -> None:
    """Print ``<command>: wrote PATH`` for every file written: on stdout, or on stderr when
    stdout carries JSON (``--json``)."""
    stream = sys.stderr if json_mode else sys.stdout
    for path in paths:
        print(f"{command}: wrote {path}", file=stream)


# --------------------------------------------------------------------------- path checks
def _nearest_existing(path: Path) -> Path:
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _probe_writable(folder: Path) -> bool:
    """Whether a file can be created in ``folder`` (tried, not guessed from the mode bits)."""
    try:
        fd, name = tempfile.mkstemp(dir=folder, prefix=".fode-probe.", suffix=".tmp")
    except OSError:
        return False
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(name)
    return True


def _check_name(path: Any, flag: str) -> Path:
    if path is None or not str(path).strip():
        raise OutputPathError(f"{flag} must name a path, got {path!r}")
    return Path(os.path.expanduser(str(path)))


def check_output_dir(path: Any, flag: str = "--out") -> Path:
    """Check, before any work, that ``path`` is (or can be created as) a writable folder.

    Raises :class:`OutputPathError` naming ``flag``: empty name, an existing file, a folder
    that cannot be created (a file in the way, no permission) or cannot be written. Creates
    nothing; returns the path.
    """
    folder = _check_name(path, flag)
    if folder.exists():
        if not folder.is_dir():
            raise OutputPathError(f"{flag} {str(path)!r} is a file, not a folder; give a folder")
        if not _probe_writable(folder):
            raise OutputPathError(f"{flag} {str(path)!r}: the folder is not writable")
        return folder
    base = _nearest_existing(folder)
    if not base.is_dir():
        raise OutputPathError(
            f"{flag} {str(path)!r} cannot be created: {str(base)!r} is a file, not a folder"
        )
    if not _probe_writable(base):
        raise OutputPathError(f"{flag} {str(path)!r} cannot be created: {str(base)!r} is not writable")
    return folder


def check_output_file(path: Any, flag: str = "--plot") -> Path:
    """Check, before any work, that a file can be written at ``path`` (its folder exists or
    can be created and is writable; ``path`` is not a folder). Raises :class:`OutputPathError`
    naming ``flag``; creates nothing; returns the path."""
    target = _check_name(path, flag)
    if target.is_dir() or str(path).endswith(("/", os.sep)):
        raise OutputPathError(f"{flag} {str(path)!r} is a folder; give a file name (e.g. plot.png)")
    if target.exists() and not os.access(target, os.W_OK):
        raise OutputPathError(f"{flag} {str(path)!r} exists and is not writable")
    check_output_dir(target.parent if str(target.parent) else ".", f"the folder of {flag}")
    return target


def check_png_name(path: Any, flag: str = "--plot") -> None:
    """ValueError naming ``flag`` unless ``path`` ends in ``.png`` (a plot is a PNG; ``x.txt``
    would hold one under a misleading name)."""
    if Path(str(path)).suffix.lower() != ".png":
        raise OutputPathError(
            f"{flag} writes a PNG image: give a file name ending in .png, got {str(path)!r}"
        )


# --------------------------------------------------------------------------- signals
@contextlib.contextmanager
def sigterm_as_sigint() -> Iterator[None]:
    """While active, SIGTERM does what SIGINT (Ctrl-C) does at that moment: it calls the
    current SIGINT handler (a run's stop-after-this-step flag, or ``KeyboardInterrupt``)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def forward(signum: int, frame: Any) -> None:
        handler = signal.getsignal(signal.SIGINT)
        if callable(handler):
            handler(signal.SIGINT, frame)
        else:
            raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, forward)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextlib.contextmanager
def signals_held() -> Iterator[list[int]]:
    """SIGINT and SIGTERM are recorded, not acted on, while active (for the few milliseconds of
    writing a manifest); yields the list of signals received."""
    received: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield received
        return
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    for s in previous:
        signal.signal(s, lambda signum, frame: received.append(signum))
    try:
        yield received
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


# --------------------------------------------------------------------------- output sets
def manifest_path(folder: str | os.PathLike, name: str) -> Path:
    """``folder/<name>.manifest.json``."""
    return Path(folder) / f"{name}{MANIFEST_SUFFIX}"


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


class OutputSet:
    """The files of one run in ``folder``, tied together by ``<name>.manifest.json``.

    Use as a context manager around the writing (files written through this module while it
    is active are recorded), or call :meth:`record` for each file::

        outputs = OutputSet(out, "drop", expected=["drop.json", "drop_trajectories.csv"])
        outputs.begin()                  # stale files gone, manifest says "running"
        ...                              # the work
        with outputs:
            write_json(out / "drop.json", data)
        outputs.finish(complete=True)    # manifest written last
    """

    def __init__(
        self, folder: str | os.PathLike, name: str, expected: Iterable[str] = (), command: str | None = None
    ) -> None:
        self.folder = Path(folder)
        self.name = name
        self.expected = list(expected)
        self.command = command if command is not None else " ".join(["fode", *sys.argv[1:]])
        self.files: list[Path] = []
        self.started = _now()
        self.finished = False
        self._token: contextvars.Token | None = None

    @property
    def manifest(self) -> Path:
        return manifest_path(self.folder, self.name)

    def record(self, path: str | os.PathLike) -> None:
        """Add a written file to the set (once)."""
        p = Path(path)
        if p not in self.files:
            self.files.append(p)

    def __enter__(self) -> OutputSet:
        self._token = _active_set.set(self)
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._token is not None:
            _active_set.reset(self._token)
            self._token = None

    def _entry(self, p: Path) -> dict:
        try:
            rel = str(p.relative_to(self.folder))
        except ValueError:
            rel = str(p.absolute())
        return {"name": rel, "bytes": p.stat().st_size, "sha256": _sha256(p)}

    def _write_manifest(
        self, status: str, complete: bool, reason: str | None, not_written: list[str]
    ) -> Path:
        data = {
            "format": MANIFEST_FORMAT,
            "name": self.name,
            "command": self.command,
            "complete": complete,
            "status": status,
            "reason": reason,
            "pid": os.getpid(),
            "started": self.started,
            "finished": None if status == "running" else _now(),
            "files": [self._entry(p) for p in self.files if p.exists()],
            "not_written": not_written,
        }
        return write_json(self.manifest, data, indent=1)

    def begin(self) -> Path:
        """Before the work: remove what an earlier run of this name left (the expected names,
        the files its manifest lists, their temporary files) and write a "running" manifest."""
        self.folder.mkdir(parents=True, exist_ok=True)
        stale = set(self.expected)
        with contextlib.suppress(OSError, ValueError, TypeError, AttributeError):
            old = json.loads(self.manifest.read_text())
            stale.update(f["name"] for f in old.get("files", []) if not os.path.isabs(f["name"]))
        for rel in stale:
            with contextlib.suppress(OSError):
                (self.folder / rel).unlink()
        for tmp in self.folder.glob(f".{self.name}*.tmp"):
            with contextlib.suppress(OSError):
                tmp.unlink()
        return self._write_manifest("running", False, "the run has not finished", [])

    def finish(self, complete: bool, status: str | None = None, reason: str | None = None) -> Path:
        """Write the manifest last: ``complete`` (the run ended normally and every expected file
        was written), ``status`` ("complete", "interrupted", "write-failed"...) and ``reason``.
        SIGINT/SIGTERM wait until it is on disk."""
        written = {str(p.relative_to(self.folder)) for p in self.files if p.is_relative_to(self.folder)}
        missing = [n for n in self.expected if n not in written]
        if missing and complete:
            complete, status = False, status if status not in (None, "complete") else "incomplete"
            reason = reason or f"not written: {', '.join(missing)}"
        status = status or ("complete" if complete else "incomplete")
        self.finished = True
        with signals_held():
            return self._write_manifest(status, complete, reason, missing)


@contextlib.contextmanager
def output_set(
    folder: str | os.PathLike | None, name: str, expected: Iterable[str] = ()
) -> Iterator[OutputSet | None]:
    """``OutputSet(folder, name, expected)``, begun, active for the block and finished when it
    ends: "complete" on a normal exit (unless the block called :meth:`OutputSet.finish`
    itself), "interrupted" on Ctrl-C/SIGTERM, "write-failed" on an ``OSError``, "failed" on
    any other exception (which then propagates). ``folder=None`` yields None (no files)."""
    if folder is None:
        yield None
        return
    outputs = OutputSet(folder, name, expected)
    outputs.begin()
    try:
        with outputs:
            yield outputs
    except KeyboardInterrupt:
        outputs.finish(False, "interrupted", "interrupted (Ctrl-C or SIGTERM)")
        raise
    except OSError as exc:
        outputs.finish(False, "write-failed", f"{exc}")
        raise
    except BaseException as exc:
        outputs.finish(False, "failed", f"{type(exc).__name__}: {exc}")
        raise
    if not outputs.finished:
        outputs.finish(complete=True)


@dataclass
class ManifestCheck:
    """What :func:`check_manifest` found: ``complete`` is True only for a finished, intact set."""

    complete: bool
    status: str
    reason: str | None
    files: list[Path] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)

    def __bool__(self) -> bool:
        return self.complete


def _pid_alive(pid: Any) -> bool:
    try:
        os.kill(int(pid), 0)
    except (OSError, ValueError, TypeError):
        return False
    return True


def check_manifest(path: str | os.PathLike, verify_hashes: bool = True) -> ManifestCheck:
    """Read ``<name>.manifest.json`` and check the set it describes.

    ``complete`` is True when the manifest says so and every listed file exists with its size
    (and SHA-256 unless ``verify_hashes=False``). Otherwise ``status`` and ``problems`` say
    why: no manifest, "running" (its process is gone: killed), "interrupted", "write-failed",
    a missing or changed file.
    """
    mpath = Path(path)
    try:
        data = json.loads(mpath.read_text())
    except FileNotFoundError:
        return ManifestCheck(False, "missing", f"no manifest {mpath}: not a complete output set")
    except (OSError, ValueError) as exc:
        return ManifestCheck(False, "unreadable", f"manifest {mpath} cannot be read: {exc}")
    if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT:
        return ManifestCheck(False, "unreadable", f"{mpath} is not a fode manifest")
    status = str(data.get("status"))
    reason = data.get("reason")
    problems: list[str] = []
    if status == "running":
        alive = _pid_alive(data.get("pid"))
        problems.append(
            "the run is still going (its process is alive)"
            if alive
            else "the run never finished: its process is gone (killed?)"
        )
    files = []
    for entry in data.get("files", []):
        p = Path(entry["name"])
        p = p if p.is_absolute() else mpath.parent / p
        files.append(p)
        if not p.exists():
            problems.append(f"{p} is missing")
        elif p.stat().st_size != entry.get("bytes"):
            problems.append(f"{p} has {p.stat().st_size} bytes, the manifest says {entry.get('bytes')}")
        elif verify_hashes and _sha256(p) != entry.get("sha256"):
            problems.append(f"{p} differs from the manifest (SHA-256)")
    for name in data.get("not_written", []):
        problems.append(f"{name} was not written")
    complete = bool(data.get("complete")) and not problems
    return ManifestCheck(complete, status, reason, files, problems)
