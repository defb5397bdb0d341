"""The package's cache folder on disk: where it is, whole entries only, checksums, locks.

Entries are files ``<key><suffix>`` (a compiled library ``.so`` from
:mod:`auv_symbolic.compiled`, or a ``.txt`` payload such as a serialised
CasADi Function, :func:`stored_text`) beside a record ``<key>.json`` holding
what the entry is and the payload's SHA-256 and size. The location and the
switches are documented in :mod:`auv_symbolic.compiled`.

An entry is used only if its record names the key and the payload's bytes have
the recorded size and SHA-256; anything else is rebuilt, never used. Builders
exclude each other with a per-entry lock file (``fcntl.lockf``: held per
process, not inherited by forked workers) and a per-entry thread lock; a build
writes into a temporary folder inside the cache and renames the payload, then
its record, into place, so a reader sees an old complete entry or a new one.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import tempfile
import threading
import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

__all__ = ["LAYOUT", "switched_off", "cache_root", "cache_dir", "writable_folder", "valid_record", "store",
           "read_payload", "stored_text", "package_fingerprint", "CacheEntry", "CacheInfo", "cache_info",
           "clear_cache", "BUILD_DIRS"]

#: the layout version: a change of a build recipe or of the entry format is a new folder
LAYOUT = "compiled-v1"
_OFF = ("0", "false", "no", "off")


def switched_off(variable: str) -> bool:
    """True when the environment variable is 0, false, no or off."""
    return os.environ.get(variable, "1").strip().lower() in _OFF


def cache_root() -> tuple[Path | None, str]:
    """The cache's base folder and where the choice came from (None: disabled)."""
    if switched_off("AUV_SYMBOLIC_CACHE"):
        return None, "disabled by AUV_SYMBOLIC_CACHE=" + os.environ.get("AUV_SYMBOLIC_CACHE", "")
    if os.environ.get("AUV_SYMBOLIC_CACHE_DIR"):
        return Path(os.environ["AUV_SYMBOLIC_CACHE_DIR"]).expanduser(), "AUV_SYMBOLIC_CACHE_DIR"
    if os.name == "nt" and os.environ.get("LOCALAPPDATA"):
        return Path(os.environ["LOCALAPPDATA"]) / "auv_symbolic", "LOCALAPPDATA"
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    if os.path.isabs(xdg):
        return Path(xdg) / "auv_symbolic", "XDG_CACHE_HOME"
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches" / "auv_symbolic", "default (~/Library/Caches)"
    return Path.home() / ".cache" / "auv_symbolic", "default (~/.cache)"


def cache_dir() -> Path | None:
    """The folder holding the entries (``<cache>/compiled-v1``), or None when disabled."""
    root, _ = cache_root()
    return None if root is None else root / LAYOUT


def writable_folder() -> Path | None:
    """:func:`cache_dir`, created (0700: its libraries are loaded as code); None if off or not writable."""
    folder = cache_dir()
    if folder is None:
        return None
    try:
        folder.mkdir(parents=True, exist_ok=True, mode=0o700)
        if not os.access(folder, os.W_OK):
            raise PermissionError(folder)
    except OSError as exc:
        warnings.warn(f"the compiled-code cache {folder} is not writable ({exc}): compiling in a temporary "
                      "folder. Fix: set AUV_SYMBOLIC_CACHE_DIR to a writable folder (or "
                      "AUV_SYMBOLIC_CACHE=0).", RuntimeWarning, stacklevel=4)
        return None
    return folder


# --------------------------------------------------------------------------
# locks: one per key in this process (threads), lockf across processes
# --------------------------------------------------------------------------
_GUARD = threading.Lock()
_KEY_LOCKS: dict[str, threading.Lock] = {}
#: build folders in use (removed at exit with their unfinished builds)
BUILD_DIRS: set = set()


def _after_fork() -> None:  # a forked child inherits locks in whatever state the parent's threads held them
    global _GUARD, _KEY_LOCKS
    _GUARD, _KEY_LOCKS = threading.Lock(), {}


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork)


def _key_lock(key: str) -> threading.Lock:
    with _GUARD:
        return _KEY_LOCKS.setdefault(key, threading.Lock())


class _FileLock:
    """Exclusive POSIX record lock on ``path`` (no-op where fcntl is missing)."""

    def __init__(self, path: Path):
        self.path, self.fd = path, None

    def __enter__(self):
        try:
            import fcntl
        except ImportError:  # pragma: no cover - Windows: rename-into-place still keeps entries whole
            return self
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o600)
        fcntl.lockf(self.fd, fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            os.close(self.fd)  # releases the lock
        return False


# --------------------------------------------------------------------------
# entries
# --------------------------------------------------------------------------
def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _checked(folder: Path, key: str) -> tuple[dict, bytes] | None:
    try:
        record = json.loads((folder / f"{key}.json").read_text(encoding="utf-8"))
        data = (folder / f"{key}{record['suffix']}").read_bytes()
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not isinstance(record, dict) or record.get("key") != key:
        return None
    return (record, data) if (record.get("sha256"), record.get("size")) == (_sha256(data), len(data)) else None


def valid_record(folder: Path, key: str) -> dict | None:
    """The entry's record if its payload has the recorded size and checksum, else None."""
    checked = _checked(folder, key)
    return None if checked is None else checked[0]


def read_payload(folder: Path, key: str) -> bytes | None:
    """The payload of a valid entry (read once, checked against its record), or None."""
    checked = _checked(folder, key)
    return None if checked is None else checked[1]


def store(folder: Path, key: str, suffix: str, produce: Callable[[Path], Path], record: dict) -> float:
    """Build the entry ``key`` under its locks, unless another builder just did; the build's time (s).

    ``produce(build_folder)`` writes the payload into the temporary folder and returns its path.
    """
    with _key_lock(key), _FileLock(folder / f"{key}.lock"):
        if valid_record(folder, key) is not None:
            return 0.0
        build = Path(tempfile.mkdtemp(prefix=".build-", dir=folder))
        BUILD_DIRS.add(build)
        try:
            t = time.perf_counter()
            payload = produce(build)
            seconds = time.perf_counter() - t
            data = payload.read_bytes()
            full = {**record, "key": key, "suffix": suffix, "sha256": _sha256(data), "size": len(data),
                    "build_seconds": seconds, "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
            (build / "record.json").write_text(json.dumps(full, indent=1), encoding="utf-8")
            os.replace(payload, folder / f"{key}{suffix}")  # the payload first: a record always names a whole file
            os.replace(build / "record.json", folder / f"{key}.json")
            return seconds
        finally:
            shutil.rmtree(build, True)
            BUILD_DIRS.discard(build)


_FINGERPRINT: list[str] = []


def package_fingerprint() -> str:
    """SHA-256 of this package's Python sources (every ``auv_symbolic/**/*.py``), once per process:
    part of every key of an entry known by how it is made, so it is rebuilt whenever the code that
    makes it may have changed."""
    if not _FINGERPRINT:
        root = Path(__file__).resolve().parent
        digest = hashlib.sha256()
        for path in sorted(root.rglob("*.py")):
            digest.update(str(path.relative_to(root)).encode())
            digest.update(path.read_bytes())
        _FINGERPRINT.append(digest.hexdigest())
    return _FINGERPRINT[0]


def stored_text(recipe: str, build: Callable[[], str], name: str) -> str:
    """``build()``, made once per machine: kept in the cache under ``recipe`` (text naming every
    input of the build; the package's source fingerprint is added) and read back, checksum
    verified, by later processes. Without a cache, ``build()`` every time."""
    folder = writable_folder()
    if folder is None:
        return build()
    key = _sha256(f"text\n{recipe}\npackage:{package_fingerprint()}".encode())
    data = read_payload(folder, key)
    if data is not None:
        return data.decode("utf-8")
    text = build()

    def produce(build_folder: Path) -> Path:
        path = build_folder / "payload.txt"
        path.write_text(text, encoding="utf-8")
        return path

    try:
        store(folder, key, ".txt", produce, {"name": name, "kind": "text", "flags": []})
    except OSError:  # a full or read-only disk: the text is still right
        pass
    return text


# --------------------------------------------------------------------------
# looking at the cache
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class CacheEntry:
    """One entry: its key, what it holds, its size (bytes) and whether its checksum holds."""

    key: str
    name: str
    kind: str
    flags: tuple[str, ...]
    created: str
    size: int
    valid: bool
    casadi: str = ""
    compiler_version: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "flags": list(self.flags)}


@dataclass(frozen=True)
class CacheInfo:
    """The cache's location (None when disabled), why there, and its entries."""

    location: str | None
    source: str
    compiler: str | None
    casadi: str
    entries: tuple[CacheEntry, ...] = field(default=())

    @property
    def total_bytes(self) -> int:
        return sum(e.size for e in self.entries)

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "total_bytes": self.total_bytes, "entries": [e.to_dict() for e in self.entries]}


def cache_info(compiler: str | None, casadi: str) -> CacheInfo:
    """What the cache holds (nothing is created or changed); ``compiler``, ``casadi``: what new
    entries are built with."""
    root, source = cache_root()
    folder = None if root is None else root / LAYOUT
    entries = []
    if folder is not None and folder.is_dir():
        keys = {p.name.split(".")[0] for p in folder.iterdir() if not p.name.startswith(".")
                and p.suffix in (".so", ".txt", ".json")}
        for key in sorted(keys):
            record = valid_record(folder, key)
            try:
                raw = record or json.loads((folder / f"{key}.json").read_text(encoding="utf-8"))
            except (OSError, ValueError):
                raw = {}
            raw = raw if isinstance(raw, dict) else {}
            payloads = [p for p in (folder / f"{key}.so", folder / f"{key}.txt") if p.exists()]
            entries.append(CacheEntry(key=key, name=str(raw.get("name", "?")), kind=str(raw.get("kind", "?")),
                                      flags=tuple(raw.get("flags", ())), created=str(raw.get("created", "?")),
                                      size=sum(p.stat().st_size for p in payloads), valid=record is not None,
                                      casadi=str(raw.get("casadi", "")),
                                      compiler_version=str(raw.get("compiler_version", ""))))
    return CacheInfo(location=None if folder is None else str(folder), source=source, compiler=compiler,
                     casadi=casadi, entries=tuple(entries))


def clear_cache() -> int:
    """Remove every entry (and any unfinished build); the number of entries removed.

    Only ``<cache>/compiled-v1`` is touched. Processes that loaded a library keep it (POSIX).
    """
    folder = cache_dir()
    if folder is None or not folder.is_dir():
        return 0
    count = len(list(folder.glob("*.json")))
    shutil.rmtree(folder, True)
    return count
