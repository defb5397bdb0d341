"""Atomic output: single files, and whole output sets.

A file is written to a temporary file in its directory, then renamed into
place, so an interrupted run never leaves a half-written file. The files of
one command (a demo's figures, ``results.json``, ``matrices.npz`` and
``report.md``) form an **output set** (:func:`output_set`): they are written
into a temporary sibling of the output directory, ``.NAME.auv-new-PID-XXXX``,
and the finished set takes the place of the directory at the end, so the
directory holds either the previous set or the new one, whole, never a mix:

* where Linux's ``renameat2(RENAME_EXCHANGE)`` exists, the new directory and
  the old one swap names in one atomic step; the old set, now under
  ``.NAME.auv-old-PID-XXXX``, is then removed;
* elsewhere the old directory is renamed aside and the new one into place,
  with SIGINT and SIGTERM held back between the two renames (a run killed
  there anyway, by SIGKILL or a power cut, is repaired by the next run: the
  old set is renamed back).

A failed or interrupted run removes its temporary directory; one left by a run
that was killed outright is removed by the next run writing to the same
place (only when the process named in it is gone). Entries of the old
directory that are not part of its set (a sweep's set nested in a demo's
directory, a note the user put there) move into the new one. An existing
directory that does not hold an output set is refused unless it is empty or
holds only files of the set (written by a version without manifests) and
other sets: an output set replaces its directory, so ``--out .`` must not
take the current directory with it. Each set holds a manifest,
``.auv-symbolic-output.json``: the command, the time and each file's size
and SHA-256.
"""

from __future__ import annotations

import contextlib
import ctypes
import datetime
import errno
import hashlib
import io
import json
import os
import re
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

import numpy as np

from .errors import OutputError

#: the manifest every output set holds
MANIFEST = ".auv-symbolic-output.json"


def ensure_output_dir(path: str | os.PathLike) -> Path:
    """Create ``path`` if needed and check that files can be written there.

    Raises
    ------
    OutputError
        If the directory cannot be created or is not writable.
    """
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create output directory {str(out)!r}: {exc.strerror or exc}. "
                          "Choose a writable --out.") from None
    if not out.is_dir() or not os.access(out, os.W_OK | os.X_OK):
        raise OutputError(f"output directory {str(out)!r} is not writable. Choose a writable --out.")
    return out


def check_output_dir(path: str | os.PathLike) -> Path:
    """Check, without creating anything, that ``path`` could be created and written.

    Lets a command fail on a bad ``--out`` before it does its work, and leave
    nothing behind when it fails for another reason later.

    Raises
    ------
    OutputError
        If ``path`` is a file, or its nearest existing ancestor is not writable.
    """
    out = Path(path).absolute()
    probe = out
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise OutputError(f"output directory {str(path)!r} cannot be created: {str(probe)!r} is a file, "
                          "not a directory. Choose another --out.")
    try:  # a real write: permission bits alone say nothing for root, or on /proc
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as exc:
        raise OutputError(f"output directory {str(path)!r} cannot be written ({str(probe)!r}: "
                          f"{exc.strerror or exc}). Choose a writable --out.") from None
    return out


def _umask() -> int:
    """The process umask. Read from /proc where there is one: setting it to 0 and back,
    the only portable way, would open a moment in which another thread's files get mode 0666."""
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file + ``os.replace``)."""
    target = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    except OSError as exc:
        raise OutputError(f"cannot write {str(target)!r}: {exc.strerror or exc}") from None
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; a result file is as readable as any other
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return target


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def to_jsonable(value: Any) -> Any:
    """Convert numpy arrays/scalars, complex numbers and tuples to JSON types.

    Complex numbers become ``{"re": .., "im": ..}``; arrays become nested lists.
    """
    if isinstance(value, Mapping):  # dict, and the read-only MappingProxyType of frozen results
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (complex, np.complexfloating)):
        return {"re": float(value.real), "im": float(value.imag)}
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return str(value)  # JSON has no NaN/inf
    if isinstance(value, Path):
        return str(value)
    return value


def atomic_write_json(path: str | os.PathLike, data: Any) -> Path:
    """Write ``data`` (numpy allowed) as indented JSON, atomically."""
    return atomic_write_text(path, json.dumps(to_jsonable(data), indent=2, sort_keys=False) + "\n")


def atomic_save_npz(path: str | os.PathLike, **arrays: Any) -> Path:
    """``numpy.savez`` into ``path`` atomically."""
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return atomic_write_bytes(path, buffer.getvalue())


def atomic_savefig(fig, path: str | os.PathLike, **kwargs: Any) -> Path:
    """``fig.savefig`` into ``path`` atomically; the format follows the suffix."""
    buffer = io.BytesIO()
    kwargs.setdefault("dpi", 120)
    # a figure with a layout engine (constrained layout) already fits its labels; "tight" would draw it
    # twice more (the demo's six figures: 4.7 of its 8 s went into drawing)
    kwargs.setdefault("bbox_inches", None if fig.get_layout_engine() is not None else "tight")
    fmt = Path(path).suffix.lstrip(".") or "png"
    fig.savefig(buffer, format=fmt, **kwargs)
    return atomic_write_bytes(path, buffer.getvalue())


def atomic_savefigs(figures: Sequence[tuple[Any, str | os.PathLike]], **kwargs: Any) -> list[Path]:
    """:func:`atomic_savefig` of several figures, drawn side by side on the machine's cores.

    Drawing dominates a report's writing (the demo: its six figures took 5 of its 8 s on one
    core). Where ``os.fork`` is safe (Linux), forked children draw a share of the figures each
    while this process draws its own; the figures are not pickled, a child writes its files and
    exits. Elsewhere, or for one figure or one core, they are drawn one after another.

    Raises
    ------
    OutputError
        A figure could not be written (the child's message is kept).
    """
    pairs = [(fig, Path(path)) for fig, path in figures]
    workers = min(len(pairs), os.cpu_count() or 1)
    if workers <= 1 or not sys.platform.startswith("linux"):
        _draw_share(pairs, kwargs)
        return [path for _, path in pairs]
    shares = [pairs[k::workers] for k in range(workers)]
    children: list[tuple[int, int]] = []
    try:
        for share in shares[1:]:
            read_end, write_end = os.pipe()
            pid = os.fork()
            if pid == 0:  # the child: draw, write, leave without running the parent's exit handlers
                os.close(read_end)
                status = 0
                try:
                    for fig, path in share:
                        atomic_savefig(fig, path, **kwargs)
                except BaseException as exc:  # noqa: BLE001 -- reported to the parent, which raises
                    os.write(write_end, f"{type(exc).__name__}: {exc}".encode("utf-8", "replace")[:4000])
                    status = 1
                os._exit(status)
            os.close(write_end)
            children.append((pid, read_end))
        _draw_share(shares[0], kwargs)
        failures = []
        for pid, read_end in children:
            _, status = os.waitpid(pid, 0)
            with os.fdopen(read_end, "rb") as pipe:
                message = pipe.read().decode("utf-8", "replace")
            if status != 0:
                failures.append(message or f"a drawing process ended with status {status}")
        children = []
        if failures:
            raise OutputError(f"cannot write the figures: {failures[0]}")
    except BaseException:
        for pid, read_end in children:  # interrupted: no child outlives the call
            with contextlib.suppress(OSError):
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
            with contextlib.suppress(OSError):
                os.close(read_end)
        raise
    return [path for _, path in pairs]


def _draw_share(pairs, kwargs) -> None:
    try:
        for fig, path in pairs:
            atomic_savefig(fig, path, **kwargs)
    except OutputError:
        raise
    except Exception as exc:  # noqa: BLE001 -- a figure that cannot be drawn (bad mathtext, ...)
        raise OutputError(f"cannot write the figures: {type(exc).__name__}: {exc}") from exc


# --------------------------------------------------------------------------------------
# output sets
# --------------------------------------------------------------------------------------
#: test hook: seconds slept before each file of an output set (lets a test interrupt the writing)
_FILE_DELAY = float(os.environ.get("AUV_SYMBOLIC_TEST_OUTPUT_DELAY", "0") or 0.0)


class OutputSet:
    """The files of one command, written into :attr:`directory` (a temporary sibling of
    :attr:`target`) and moved into place whole when the ``with output_set(...)`` block ends.

    Attributes
    ----------
    target : Path
        Where the set goes (the command's ``--out``), symbolic links resolved.
    directory : Path
        Where its files are written meanwhile.
    command : str
    """

    def __init__(self, target: Path, directory: Path, command: str):
        self.target = target
        self.directory = directory
        self.command = command
        self._names: list[str] = []

    def path(self, name: str) -> Path:
        """The temporary path of the file ``name`` of the set (a plain file name, no folders)."""
        if not name or Path(name).name != name or name.startswith(".auv-"):
            raise OutputError(f"output set file {name!r}: a plain file name is needed")
        if _FILE_DELAY:
            time.sleep(_FILE_DELAY)
        if name not in self._names:
            self._names.append(name)
        return self.directory / name

    @property
    def names(self) -> tuple[str, ...]:
        """The set's file names, in the order they were asked for."""
        return tuple(self._names)

    @property
    def written(self) -> list[Path]:
        """The set's files at their final place (:attr:`target` / name)."""
        return [self.target / name for name in self._names]


def _pid_alive(pid: int) -> bool:
    if os.name == "nt":  # os.kill(pid, 0) would send CTRL_C_EVENT there: leave the directory alone
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _sibling_pattern(target: Path) -> re.Pattern:
    return re.compile(rf"^\.{re.escape(target.name)}\.auv-(new|old)-(\d+)-[^/]+$")


def _read_manifest(directory: Path) -> dict | None:
    try:
        data = json.loads((directory / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and isinstance(data.get("files"), dict) else None


def _set_files(directory: Path, expected: Iterable[str]) -> set[str] | None:
    """The names of the output set ``directory`` holds; None if it holds files of no set.

    With a manifest, its files; without one (a set written before manifests, or an empty
    directory), every entry must be a file named in ``expected`` or a directory that is
    itself a set (a manifest, or only plain files).
    """
    manifest = _read_manifest(directory)
    if manifest is not None:
        return set(manifest["files"]) | {MANIFEST}
    expected = set(expected)
    own = set()
    for entry in directory.iterdir():
        if entry.is_file() and not entry.is_symlink() and entry.name in expected:
            own.add(entry.name)
        elif entry.is_dir() and not entry.is_symlink() and _looks_like_a_set(entry):
            continue
        else:
            return None
    return own


def _looks_like_a_set(directory: Path) -> bool:
    if _read_manifest(directory) is not None:
        return True
    try:
        return all(e.is_file() and not e.is_symlink() for e in directory.iterdir())
    except OSError:
        return False


def _clean_leftovers(target: Path) -> None:
    """Remove the temporary directories of dead runs beside ``target``; put back an old
    set a killed run had renamed aside (the two-rename fallback)."""
    parent = target.parent
    pattern = _sibling_pattern(target)
    try:
        entries = sorted(parent.iterdir())
    except OSError:
        return
    for entry in entries:
        match = pattern.match(entry.name)
        if not match or not entry.is_dir() or int(match.group(2)) == os.getpid() \
                or _pid_alive(int(match.group(2))):
            continue
        kind = match.group(1)
        if not target.exists() and kind == "old":
            with contextlib.suppress(OSError):
                os.rename(entry, target)  # killed between the two renames: the old set goes back
                continue
        if kind == "new" and target.is_dir():
            _restore_carried(entry, target)
        shutil.rmtree(entry, ignore_errors=True)


def _restore_carried(new: Path, target: Path) -> None:
    """Entries carried into a new set that never reached its place go back to the old one."""
    manifest = _read_manifest(new)
    if manifest is None:
        return
    for name in manifest.get("carried", []):
        source, dest = new / name, target / name
        if source.exists() and not dest.exists():
            with contextlib.suppress(OSError):
                os.rename(source, dest)


def check_output_set(path: str | os.PathLike, expected: Sequence[str] = ()) -> Path:
    """Check, before the work, that an output set can take the place of ``path``.

    Creates nothing; removes the leftovers of killed runs beside ``path``.

    Parameters
    ----------
    path : str or PathLike
        The output directory (``--out``).
    expected : sequence of str
        The file names the command writes: an existing directory without a
        manifest may hold only these (and other output sets).

    Returns
    -------
    Path
        ``path``, absolute, symbolic links resolved.

    Raises
    ------
    OutputError
        ``path`` is a file, cannot be created or written, holds a file of the
        set as a directory, or is a directory that holds no output set.
    """
    out = check_output_dir(path)
    target = Path(os.path.realpath(out))
    if target.exists():
        _clean_leftovers(target)
        if not os.access(target.parent, os.W_OK | os.X_OK):
            raise OutputError(f"output directory {str(path)!r} cannot be replaced: its parent "
                              f"{str(target.parent)!r} is not writable. Choose a writable --out.")
        own = _own_files(target, expected, str(path))
        for name in expected:
            entry = target / name
            if name not in own and (entry.exists() or entry.is_symlink()):
                raise OutputError(f"cannot write {str(entry)!r}: a {'directory' if entry.is_dir() else 'file'} "
                                  "of that name is in the way and is no file of the previous set. Remove it or "
                                  "choose another --out.")
    else:
        _clean_leftovers(target)
    return target


def _own_files(target: Path, expected: Sequence[str], shown: str) -> set[str]:
    """The files of the set ``target`` holds (see :func:`_set_files`); OutputError if it holds none."""
    try:
        own = _set_files(target, expected)
        if own is not None:
            return own
        foreign = sorted(e.name for e in target.iterdir() if not _is_set_entry(e, expected))
    except OSError as exc:
        raise OutputError(f"output directory {shown!r} cannot be read: {exc.strerror or exc}") from None
    raise OutputError(
        f"output directory {shown!r} holds files that are not an auv-symbolic output set "
        f"({', '.join(foreign[:3])}{', ...' if len(foreign) > 3 else ''}); an output set replaces "
        "its directory whole, so choose a new or empty --out, or one auv-symbolic wrote.")


def _is_set_entry(entry: Path, expected: Iterable[str]) -> bool:
    if entry.is_dir() and not entry.is_symlink():
        return _looks_like_a_set(entry)
    return entry.is_file() and entry.name in set(expected)


@contextlib.contextmanager
def output_set(path: str | os.PathLike, command: str, expected: Sequence[str] = ()) -> Iterator[OutputSet]:
    """Write the files of one command as a set that replaces ``path`` whole.

    Inside the block, write each file to ``out.path(name)`` (atomically, with
    the ``atomic_*`` functions here); when the block ends the set takes the
    place of ``path`` (see the module docstring). If the block raises (or is
    interrupted), the temporary directory is removed and ``path`` is left as
    it was.

    Parameters
    ----------
    path : str or PathLike
        The output directory; created with its parents if needed.
    command : str
        Recorded in the manifest (``"demo"``, ``"sweep"``, ...).
    expected : sequence of str
        As for :func:`check_output_set` (checked again here).

    Yields
    ------
    OutputSet

    Raises
    ------
    OutputError
        As :func:`check_output_set`, or when the set cannot be moved into place.

    Examples
    --------
    >>> with output_set("out", "demo", ["results.json"]) as out:     # doctest: +SKIP
    ...     atomic_write_json(out.path("results.json"), {"ok": True})
    >>> out.written                                                  # doctest: +SKIP
    [PosixPath('/abs/out/results.json')]
    """
    target = check_output_set(path, expected)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        directory = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.auv-new-{os.getpid()}-"))
        os.chmod(directory, 0o777 & ~_umask())
    except OSError as exc:
        raise OutputError(f"cannot create a temporary directory beside {str(target)!r}: "
                          f"{exc.strerror or exc}. Choose a writable --out.") from None
    out = OutputSet(target, directory, command)
    try:
        yield out
        _write_manifest(out, carried=_carried_entries(out, expected))
        _commit(out)
    except BaseException:
        shutil.rmtree(directory, ignore_errors=True)
        raise


def _carried_entries(out: OutputSet, expected: Sequence[str]) -> list[str]:
    """The entries of the old directory that are no file of its set: they move into the new one."""
    if not out.target.is_dir():
        return []
    own = _own_files(out.target, expected, str(out.target))
    return sorted(e.name for e in out.target.iterdir() if e.name not in own)


def _write_manifest(out: OutputSet, carried: list[str]) -> None:
    files = {}
    for name in out.names:
        data = (out.directory / name).read_bytes()
        files[name] = {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    clash = sorted(set(carried) & set(files))
    if clash:
        raise OutputError(f"cannot write {str(out.target / clash[0])!r}: an entry of that name that is no file "
                          "of the previous set is in the way. Remove it or choose another --out.")
    manifest = {"command": out.command, "created": datetime.datetime.now(datetime.timezone.utc).isoformat(),
                "files": files, "carried": carried}
    atomic_write_json(out.directory / MANIFEST, manifest)


def _commit(out: OutputSet) -> None:
    """Move the finished set into place: the new directory replaces the old one whole."""
    target, new = out.target, out.directory
    _fsync_directory(new)
    old = None
    try:
        with _signals_held():
            carried: list[str] = []
            try:
                if not target.exists():
                    os.rename(new, target)
                else:
                    for name in (_read_manifest(new) or {}).get("carried", []):
                        os.rename(target / name, new / name)
                        carried.append(name)
                    aside = new.with_name(f".{target.name}.auv-old-{os.getpid()}-{new.name.rsplit('-', 1)[-1]}")
                    if _exchange(new, target):  # one atomic step: `new` holds the old set now
                        old = new
                        with contextlib.suppress(OSError):
                            os.rename(new, aside)
                            old = aside
                    else:
                        os.rename(target, aside)
                        try:
                            os.rename(new, target)
                        except OSError:
                            os.rename(aside, target)
                            raise
                        old = aside
            except OSError as exc:
                for name in carried:  # the previous set stays, with what it held
                    with contextlib.suppress(OSError):
                        os.rename(new / name, target / name)
                raise OutputError(f"cannot move the output set into {str(target)!r}: {exc.strerror or exc}. "
                                  "The previous set is left as it was.") from None
            _fsync_directory(target.parent)
    finally:  # also when a SIGINT held back during the renames goes off at the end of the block
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


def _exchange(a: Path, b: Path) -> bool:
    """Swap two directory entries atomically (Linux renameat2 RENAME_EXCHANGE); False where it
    does not exist or the file system does not support it."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code), str(b))


def _fsync_directory(path: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM wait until the block ends (main thread only: signal handlers live there)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[sig] = signal.signal(sig, lambda number, frame: caught.append(number))
        except (ValueError, OSError):
            pass
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for sig in caught:
            handler = previous.get(sig)
            if callable(handler):
                handler(sig, None)
            elif handler == signal.SIG_DFL:
                os.kill(os.getpid(), sig)
