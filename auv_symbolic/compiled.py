"""CasADi Functions compiled to C, built once per machine: the compiler, the flags, the cache.

The Jacobian kernel (:mod:`auv_symbolic.jacobians`) and the simulator's run
(:mod:`auv_symbolic.simulate`) compile their Functions through
:func:`compile_function`. The C code CasADi generates for a Function is
compiled into a shared library that is kept in a cache folder and loaded
(``casadi.external``) by every later process that needs the same Function:
the compile is paid once per machine, a load costs milliseconds.

Where the cache is
------------------
``$AUV_SYMBOLIC_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/auv_symbolic``, else
``~/.cache/auv_symbolic`` (``~/Library/Caches/auv_symbolic`` on macOS,
``%LOCALAPPDATA%\\auv_symbolic`` on Windows). ``AUV_SYMBOLIC_CACHE=0`` (or
``false``, ``no``, ``off``) disables it: each process then compiles into a
private temporary folder, removed once the library is loaded.
``AUV_SYMBOLIC_JIT=0`` disables compilation altogether (every caller runs
CasADi's virtual machine, which gives the same results).
``auv-symbolic cache info`` shows the cache, ``auv-symbolic cache clear``
empties it.

Layout, in ``<cache>/compiled-v1/`` (created private to the user, 0700: its
libraries are loaded as code)::

    <key>.so      the compiled library
    <key>.json    what it is (function name, flags, compiler, CasADi version)
                  and the SHA-256 and size of <key>.so
    <key>.lock    held (POSIX lockf) by the one process building <key>
    .build-*/     a build in progress (source, object), renamed into place

The key is the SHA-256 of the C source CasADi generates for the Function (or
of its serialised form, when the caller keeps it: the Jacobian kernel), the
compiler's resolved path and its ``--version`` line, the flags, the CasADi
version, the platform and the layout version: a change of any of them is a
different entry.

A Function may also be filed by how it is made (:func:`recipe_key`: the caller's
description of every input, with the fingerprint of this package's sources):
:func:`load_compiled` then finds it in a later process without building the
Function at all.

An entry is loaded only if its record names the key and the library's bytes
have the recorded size and SHA-256; anything else (a truncated or altered
library, a missing or unreadable record) is rebuilt, never loaded. Builders
exclude each other with a per-entry lock (``fcntl.lockf``: held per process,
not inherited by forked workers) and a per-entry thread lock; a build writes
into a temporary folder and renames the library, then its record, into
place, so a reader sees an old complete entry or a new complete one.
"""

from __future__ import annotations

import atexit
import hashlib
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import casadi as ca

from ._disk_cache import (BUILD_DIRS, LAYOUT, CacheEntry, CacheInfo, cache_dir, package_fingerprint, store,
                          switched_off, valid_record, writable_folder)
from ._disk_cache import cache_info as disk_cache_info
from ._disk_cache import clear_cache as disk_clear_cache

__all__ = ["c_compiler", "compile_function", "compile_uncached", "function_key", "recipe_key", "load_compiled",
           "package_fingerprint", "BIT_EXACT_FLAGS", "FAST_FLAGS",
           "cache_key", "cache_dir", "cache_info", "clear_cache", "compile_events", "CacheInfo", "CacheEntry",
           "CompileEvent"]

#: no fast-math and no FMA contraction: the compiled code performs the same IEEE operations in
#: the same order as CasADi's SX virtual machine, so its results are bit-identical (tested). -O1:
#: on the Jacobian kernel (8037 instructions) it compiles in about half the time of -O2 and
#: evaluates as fast (``auv-symbolic bench linearise --flags`` measures both)
BIT_EXACT_FLAGS: tuple[str, ...] = ("-O1", "-fno-fast-math", "-ffp-contract=off")
#: the compiler's defaults at -O1 (FMA contraction allowed where the target has it: results may differ
#: from the VM by round-off). On the README loop's 40 s simulator run (frozen Newton) -O1 compiled in
#: 10.5 s against 17.4 s at -O2 (-O0: 4.3 s) and ran as fast (69 ms against 75 ms; -O0: 401 ms)
FAST_FLAGS: tuple[str, ...] = ("-O1",)
#: flags every build adds (position-independent shared library, libm linked)
_BUILD_FLAGS: tuple[str, ...] = ("-fPIC", "-shared")
#: read at every key computation (tests replace it to stand for another CasADi)
CASADI_VERSION = ca.__version__
#: the longest a compiler run may take (s)
COMPILE_TIMEOUT = 1800.0


def c_compiler() -> str | None:
    """The C compiler used (``$CC``, gcc or cc on the PATH), or None; ``AUV_SYMBOLIC_JIT=0`` disables it."""
    if switched_off("AUV_SYMBOLIC_JIT"):
        return None
    for cand in (os.environ.get("CC"), "gcc", "cc"):
        if cand and shutil.which(cand):
            return shutil.which(cand)
    return None


_VERSIONS: dict[tuple, str] = {}


def compiler_version(compiler: str) -> str:
    """The first line of ``compiler --version`` (memoised per path and modification time)."""
    real = os.path.realpath(compiler)
    try:
        stamp = os.stat(real).st_mtime_ns
    except OSError:
        stamp = 0
    key = (compiler, real, stamp)
    if key not in _VERSIONS:
        try:
            out = subprocess.run([compiler, "--version"], capture_output=True, text=True, timeout=60).stdout
        except (OSError, subprocess.SubprocessError):
            out = ""
        _VERSIONS[key] = (out.strip().splitlines() or ["unknown"])[0]
    return _VERSIONS[key]


def platform_tag() -> str:
    """Operating system and machine, e.g. ``linux-x86_64``."""
    return f"{sys.platform}-{platform.machine()}"


def cache_key(serialized: str, *, compiler: str, compiler_version: str, flags: Sequence[str],
              casadi_version: str, platform: str) -> str:
    """The cache key (64 hex digits) of a Function's serialised form built with this toolchain.

    Examples
    --------
    >>> k = cache_key("f", compiler="/usr/bin/gcc", compiler_version="gcc 12", flags=["-O1"],
    ...               casadi_version="3.8.2", platform="linux-x86_64")
    >>> k != cache_key("f", compiler="/usr/bin/gcc", compiler_version="gcc 12", flags=["-O2"],
    ...                casadi_version="3.8.2", platform="linux-x86_64")
    True
    """
    fields = {"layout": LAYOUT, "build_flags": list(_BUILD_FLAGS), "function": hashlib.sha256(
        serialized.encode()).hexdigest(), "compiler": os.path.realpath(compiler), "compiler_name": compiler,
              "compiler_version": compiler_version, "flags": list(flags), "casadi": casadi_version,
              "platform": platform}
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()


# --------------------------------------------------------------------------
# what happened: one record per compile_function call that found or built code
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class CompileEvent:
    """One request for compiled code: ``how`` is "loaded" (from the cache), "built" (and stored),
    "built, not cached" (cache disabled or not writable), "pending" (a detached background builder
    started; it finishes even if this process exits first),
    or "failed" (``detail`` says why); ``seconds`` its wall time."""

    name: str
    key: str
    how: str
    seconds: float
    flags: tuple[str, ...] = ()
    detail: str = ""


_EVENTS: deque = deque(maxlen=512)


def compile_events() -> tuple[CompileEvent, ...]:
    """The requests for compiled code made by this process, oldest first (the last 512)."""
    return tuple(_EVENTS)


# --------------------------------------------------------------------------
# this process's state: loaded entries, builds running in the background
# --------------------------------------------------------------------------
_LOADED: dict[str, ca.Function] = {}
#: background builders started by this process (detached: they finish even if it exits)
_PENDING: dict[str, subprocess.Popen] = {}
_FAILED: dict[str, str] = {}
_RUNNING: set = set()  # compiler processes of this process's own builds (killed at exit)


def _after_fork() -> None:  # the builders are the parent's to wait for
    global _PENDING, _RUNNING
    _PENDING, _RUNNING = {}, set()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork)


def _kill_running() -> None:
    for proc in list(_RUNNING):
        try:
            if os.name == "posix":
                os.killpg(proc.pid, 9)
            else:  # pragma: no cover
                proc.kill()
        except OSError:
            pass
    for folder in list(BUILD_DIRS):
        shutil.rmtree(folder, True)


atexit.register(_kill_running)


# --------------------------------------------------------------------------
# entries
# --------------------------------------------------------------------------
def _load(folder: Path, key: str, name: str) -> ca.Function | None:
    if valid_record(folder, key) is None:
        return None
    try:
        return ca.external(name, str(folder / f"{key}.so"))
    except RuntimeError:  # a library that passed the checksum but does not load: rebuilt
        return None


def _source(fn: ca.Function) -> str:
    gen = ca.CodeGenerator(f"{fn.name()}.c")
    gen.add(fn)
    return gen.dump()


def _compile(source: str, name: str, compiler: str, flags: Sequence[str], build: Path) -> Path:
    """``source`` compiled into ``build/<name>.so``; RuntimeError with the compiler's message."""
    (build / f"{name}.c").write_text(source, encoding="utf-8")
    # a relative source name keeps the library's bytes independent of the temporary folder
    cmd = [compiler, *flags, *_BUILD_FLAGS, f"{name}.c", "-o", f"{name}.so", "-lm"]
    # its own process group, so that killing it at exit also stops the compiler proper (cc1)
    proc = subprocess.Popen(cmd, cwd=build, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=os.name == "posix")
    _RUNNING.add(proc)
    try:
        out, _ = proc.communicate(timeout=COMPILE_TIMEOUT)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, 9) if os.name == "posix" else proc.kill()
        out, _ = proc.communicate()
    finally:
        _RUNNING.discard(proc)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}): {out.strip()[-2000:]}")
    return build / f"{name}.so"


def _store(folder: Path, key: str, name: str, source: str, compiler: str, flags: Sequence[str]) -> float:
    """Build the library ``key`` (unless another builder just did); the compile time (s)."""
    record = {"name": name, "kind": "library", "flags": list(flags), "compiler": os.path.realpath(compiler),
              "compiler_version": compiler_version(compiler), "casadi": CASADI_VERSION, "platform": platform_tag()}
    return store(folder, key, ".so", lambda build: _compile(source, name, compiler, flags, build), record)


def compile_uncached(fn: ca.Function, *, flags: Sequence[str] = BIT_EXACT_FLAGS) -> tuple[ca.Function, float]:
    """``fn`` compiled now into a temporary folder, whatever the cache holds, and the compiler's
    wall time (s): what a cold cache costs (the benchmarks measure flags with it).

    Raises RuntimeError without a compiler or when the build fails.
    """
    cc = c_compiler()
    if cc is None:
        raise RuntimeError("no C compiler (or AUV_SYMBOLIC_JIT=0)")
    source = _source(fn)
    folder = Path(tempfile.mkdtemp(prefix="auv_symbolic_jit_"))
    try:  # removed once the library is loaded (POSIX needs no file for it)
        t = time.perf_counter()
        lib = _compile(source, fn.name(), cc, tuple(flags), folder)
        seconds = time.perf_counter() - t
        return ca.external(fn.name(), str(lib)), seconds
    finally:
        if os.name == "posix":
            shutil.rmtree(folder, True)
        else:  # pragma: no cover - a loaded DLL cannot be removed
            atexit.register(shutil.rmtree, folder, True)


def _start_builder(folder: Path, key: str, name: str, source: str, compiler: str, flags) -> bool:
    """Build the entry in a detached process (``python -m auv_symbolic.compiled``), which finishes
    even if this process exits first; one at a time per process. False if one is running."""
    if any(proc.poll() is None for proc in _PENDING.values()) or os.name != "posix":
        return False
    fd, path = tempfile.mkstemp(prefix=".source-", suffix=".c", dir=folder)
    with os.fdopen(fd, "w", encoding="utf-8") as fh:
        fh.write(source)
    cmd = [sys.executable, "-m", "auv_symbolic.compiled", str(folder), key, name, path, compiler, *flags]
    # this very package, whatever the child's working folder and sys.path would find
    here = str(Path(__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([here, *filter(None, [os.environ.get("PYTHONPATH")])])}
    _PENDING[key] = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL, start_new_session=True, env=env)
    return True


def _pending(key: str, wait: bool) -> bool:
    """True while a builder of this process works on ``key`` (``wait``: until it is done)."""
    proc = _PENDING.get(key)
    if proc is None:
        return False
    if wait:
        proc.wait()
    if proc.poll() is None:
        return True
    del _PENDING[key]
    if proc.returncode != 0:
        _FAILED[key] = f"the background build exited with {proc.returncode}"
    return False


def function_key(fn: ca.Function, flags: Sequence[str] = BIT_EXACT_FLAGS, *,
                 serialized: str | None = None) -> str | None:
    """The cache key of ``fn`` built with the current compiler and ``flags`` (None without a compiler).

    Keyed by ``serialized`` (``fn.serialize()``) when the caller has it already (the Jacobian
    kernel keeps it: no cost), else by the C source CasADi generates for ``fn``, which a build
    needs anyway and which is the cheaper of the two for large MX Functions (the README loop's
    40 s run: source 0.12 s and 0.7 MB, serialised form 0.16 s and 12 MB).
    """
    return _key_and_source(fn, tuple(flags), serialized)[0]


def _key_and_source(fn: ca.Function, flags: tuple, serialized: str | None) -> tuple[str | None, str | None]:
    cc = c_compiler()
    if cc is None:
        return None, None
    source = None if serialized else _source(fn)
    text = f"serialized:{serialized}" if serialized else f"source:{source}"
    return cache_key(text, compiler=cc, compiler_version=compiler_version(cc), flags=flags,
                     casadi_version=CASADI_VERSION, platform=platform_tag()), source


def recipe_key(recipe: str, flags: Sequence[str] = BIT_EXACT_FLAGS) -> str | None:
    """A cache key for a Function known by how it is made, so a later process can load its
    compiled code (:func:`load_compiled`) without building the Function at all.

    ``recipe`` is text the caller derives from *every* input of the build (e.g. a model's
    ``model_id``, the bytes of the matrices it closes the loop with, the options); the key adds
    :func:`package_fingerprint` (the code that builds it), the compiler and its version, the
    flags, the CasADi version and the platform. None without a compiler.

    Examples
    --------
    >>> key = recipe_key("closed loop of nps_auv2 with K = ...", FAST_FLAGS)      # doctest: +SKIP
    >>> run = load_compiled(key, "run") or compile_function(build_run(), flags=FAST_FLAGS, key=key)  # doctest: +SKIP
    """
    cc = c_compiler()
    if cc is None:
        return None
    return cache_key("recipe:" + recipe + "\npackage:" + package_fingerprint(), compiler=cc,
                     compiler_version=compiler_version(cc), flags=flags, casadi_version=CASADI_VERSION,
                     platform=platform_tag())


def load_compiled(key: str | None, name: str) -> ca.Function | None:
    """The cached Function ``name`` stored under ``key`` (checksum verified), or None (no entry, a
    damaged one, the cache off, or ``key`` None). Builds nothing."""
    if key is None:
        return None
    if key in _LOADED:
        return _LOADED[key]
    folder = cache_dir()
    if folder is None or not folder.is_dir():
        return None
    t0 = time.perf_counter()
    out = _load(folder, key, name)
    if out is not None:
        _LOADED[key] = out
        _EVENTS.append(CompileEvent(name, key, "loaded", time.perf_counter() - t0, (), "by recipe"))
    return out


def compile_function(fn: ca.Function, *, flags: Sequence[str] = BIT_EXACT_FLAGS, background: bool = False,
                     key: str | None = None) -> ca.Function | None:
    """``fn`` compiled to C and loaded (from the cache when built before), same inputs, outputs, names.

    Parameters
    ----------
    fn : casadi.Function
        An SX or MX Function (``map``/``mapaccum`` inside are fine).
    flags : sequence of str
        Compiler flags; :data:`BIT_EXACT_FLAGS` (default) keeps the virtual machine's bits.
    background : bool
        On a cache miss, start the build in a detached process (it finishes even if this one
        exits; one at a time per process) and return None at once; a later call with the same
        Function loads the finished entry. Ignored (None returned) when the cache is disabled.
    key : str, optional
        ``function_key(fn, flags)``, if the caller keeps it (saves computing it again), or a
        :func:`recipe_key` (the entry is then found by :func:`load_compiled` without ``fn``).

    Returns
    -------
    casadi.Function or None
        None when there is no C compiler (or ``AUV_SYMBOLIC_JIT=0``), the build fails, or a
        background build is not finished: the caller evaluates ``fn`` itself.

    Examples
    --------
    >>> x = ca.SX.sym("x")
    >>> f = compile_function(ca.Function("square", [x], [x * x], ["x"], ["y"]))  # doctest: +SKIP
    >>> float(f(3.0)), f.name_out()                                              # doctest: +SKIP
    (9.0, ['y'])
    """
    cc = c_compiler()
    if cc is None:
        return None
    flags = tuple(flags)
    t0 = time.perf_counter()
    source = None
    if key is None:
        key, source = _key_and_source(fn, flags, None)
    name = fn.name()
    if key in _LOADED:
        return _LOADED[key]
    if _pending(key, wait=not background):
        return None
    if key in _FAILED:
        return None
    folder = writable_folder()

    def event(how: str, detail: str = "") -> None:
        _EVENTS.append(CompileEvent(name, key, how, time.perf_counter() - t0, flags, detail))

    out = None if folder is None else _load(folder, key, name)
    if out is not None:
        _LOADED[key] = out
        event("loaded")
        return out
    try:
        if folder is None:
            if background:
                return None
            out, seconds = compile_uncached(fn, flags=flags)
            event("built, not cached", f"compiled in {seconds:.2f} s")
            return out
        source = source or _source(fn)
        if background:
            if _start_builder(folder, key, name, source, cc, flags):
                event("pending")
            return None
        seconds = _store(folder, key, name, source, cc, flags)
        out = _load(folder, key, name)
        if out is None:
            raise RuntimeError(f"the entry {folder / key}.so does not load after its build")
    except Exception as exc:  # noqa: BLE001 - no working toolchain: the virtual machine is always there
        _FAILED[key] = str(exc)
        event("failed", str(exc))
        return None
    _LOADED[key] = out
    event("built" if seconds > 0.0 else "loaded", f"compiled in {seconds:.2f} s" if seconds else
          "built meanwhile by another process")
    return out


def cache_info() -> CacheInfo:
    """What the cache holds (nothing is created or changed), and what new entries are built with.

    Examples
    --------
    >>> info = cache_info()                                  # doctest: +SKIP
    >>> info.location, len(info.entries), info.total_bytes   # doctest: +SKIP
    """
    return disk_cache_info(c_compiler(), CASADI_VERSION)


def clear_cache() -> int:
    """Remove every entry (and any unfinished build) of the cache; the number of entries removed.

    Only ``<cache>/compiled-v1`` is touched. Processes that loaded a library keep it (POSIX).
    """
    _LOADED.clear()
    _FAILED.clear()
    return disk_clear_cache()


if __name__ == "__main__":  # a background builder (_start_builder): FOLDER KEY NAME SOURCE_FILE CC FLAGS...
    _folder, _key, _name, _source_file, _cc, *_flags = sys.argv[1:]
    try:
        _store(Path(_folder), _key, _name, Path(_source_file).read_text(encoding="utf-8"), _cc, _flags)
    finally:
        os.unlink(_source_file)
