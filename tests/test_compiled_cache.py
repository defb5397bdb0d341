"""The compiled-code cache (auv_symbolic.compiled): built once per machine, loaded by every later
process, never a damaged entry loaded, rebuilt on any change of function, compiler, flags or CasADi.

Each test has its own cache folder (``AUV_SYMBOLIC_CACHE_DIR``) and forgets what this process
loaded before, so "built" and "loaded" are what the cache on disk decides. The values of every
compiled Function are checked against CasADi's virtual machine on the same inputs.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from auv_symbolic import compiled
from auv_symbolic.compiled import BIT_EXACT_FLAGS, FAST_FLAGS, c_compiler, cache_key, compile_function

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(c_compiler() is None, reason="no C compiler")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A private, empty cache; this process's memory of loaded entries forgotten."""
    folder = tmp_path / "cache"
    monkeypatch.setenv("AUV_SYMBOLIC_CACHE_DIR", str(folder))
    monkeypatch.delenv("AUV_SYMBOLIC_CACHE", raising=False)
    monkeypatch.delenv("AUV_SYMBOLIC_JIT", raising=False)
    monkeypatch.setattr(compiled, "_LOADED", {})
    monkeypatch.setattr(compiled, "_FAILED", {})
    return folder / compiled.LAYOUT


def _forget(monkeypatch) -> None:
    monkeypatch.setattr(compiled, "_LOADED", {})


def _function(scale: float = 1.0, name: str = "cached_probe") -> ca.Function:
    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p")
    y = ca.sin(x) * p + scale * x ** 3 - ca.exp(-x * p)
    return ca.Function(name, [x, p], [y, ca.sumsqr(y)], ["x", "p"], ["y", "norm2"])


def _assert_same_values(fn: ca.Function, fc: ca.Function) -> None:
    rng = np.random.default_rng(3)
    for _ in range(5):
        x, p = rng.normal(size=3), rng.normal()
        for a, b in zip(fn(x, p), fc(x, p)):
            assert np.array_equal(np.array(a), np.array(b))  # BIT_EXACT_FLAGS: the VM's bits


def _last_how(fn_name: str) -> str:
    return [e for e in compiled.compile_events() if e.name == fn_name][-1].how


def test_compiled_function_keeps_names_and_the_virtual_machines_bits(cache):
    fn = _function()
    fc = compile_function(fn)
    assert fc.name_in() == ["x", "p"] and fc.name_out() == ["y", "norm2"] and fc.name() == fn.name()
    _assert_same_values(fn, fc)
    assert _last_how(fn.name()) == "built"
    assert len(list(cache.glob("*.so"))) == 1 and len(list(cache.glob("*.json"))) == 1
    assert not list(cache.glob(".build-*"))  # the temporary build folder is gone


def test_key_changes_with_every_ingredient():
    base = dict(compiler="/usr/bin/gcc", compiler_version="gcc 12.2.0", flags=("-O1",), casadi_version="3.8.2",
                platform="linux-x86_64")
    k0 = cache_key("function A", **base)
    assert k0 == cache_key("function A", **base) and len(k0) == 64
    changed = [cache_key("function B", **base)]
    for field, value in (("compiler", "/usr/bin/clang"), ("compiler_version", "gcc 13.1.0"), ("flags", ("-O2",)),
                         ("casadi_version", "3.8.3"), ("platform", "darwin-arm64")):
        changed.append(cache_key("function A", **{**base, field: value}))
    assert k0 not in changed and len(set(changed)) == len(changed)
    # two Functions that differ in one constant have different keys (by their C source), and a key
    # by the serialised form is another key again
    f1, f2 = _function(1.0), _function(2.0)
    assert compiled.function_key(f1) == compiled.function_key(_function(1.0)) != compiled.function_key(f2)
    assert compiled.function_key(f1, serialized=f1.serialize()) != compiled.function_key(f1)


def test_cache_is_invalidated_by_function_compiler_flags_and_casadi_version(cache, monkeypatch, tmp_path):
    fn = _function()
    compile_function(fn)
    assert _last_how(fn.name()) == "built"
    _forget(monkeypatch)
    compile_function(fn)
    assert _last_how(fn.name()) == "loaded"

    # another function (one constant changed)
    _forget(monkeypatch)
    other = _function(2.0)
    _assert_same_values(other, compile_function(other))
    assert _last_how(other.name()) == "built"

    # other flags
    _forget(monkeypatch)
    compile_function(fn, flags=FAST_FLAGS)
    assert _last_how(fn.name()) == "built"

    # another CasADi version (the constant every key reads), then back: the old entry is still there
    _forget(monkeypatch)
    monkeypatch.setattr(compiled, "CASADI_VERSION", "99.0.0")
    compile_function(fn)
    assert _last_how(fn.name()) == "built"
    monkeypatch.setattr(compiled, "CASADI_VERSION", ca.__version__)
    _forget(monkeypatch)
    compile_function(fn)
    assert _last_how(fn.name()) == "loaded"

    # another compiler version (same path)
    _forget(monkeypatch)
    monkeypatch.setattr(compiled, "compiler_version", lambda cc: "gcc (faked) 99.1")
    compile_function(fn)
    assert _last_how(fn.name()) == "built"
    monkeypatch.undo()  # everything above restored, the cache folder with it: set it again
    monkeypatch.setenv("AUV_SYMBOLIC_CACHE_DIR", str(cache.parent))
    monkeypatch.setattr(compiled, "_LOADED", {})

    # another compiler (a wrapper around the same gcc: another path, the same --version line)
    wrapper = tmp_path / "cc-wrapper"
    wrapper.write_text(f"#!/bin/sh\nexec {c_compiler()} \"$@\"\n")
    wrapper.chmod(0o755)
    monkeypatch.setenv("CC", str(wrapper))
    assert c_compiler() == str(wrapper)
    _assert_same_values(fn, compile_function(fn))
    assert _last_how(fn.name()) == "built"
    assert len(list(cache.glob("*.so"))) == 6


@pytest.mark.parametrize("damage", ["truncated", "flipped byte", "bad record", "record of another key",
                                    "library missing"])
def test_a_damaged_entry_is_rebuilt_and_never_loaded(cache, monkeypatch, damage):
    fn = _function()
    compile_function(fn)
    (lib,) = cache.glob("*.so")
    record = lib.with_suffix(".json")
    data = lib.read_bytes()

    def replace(path: Path, content: bytes) -> None:
        # a new file renamed over the entry: this process has the old library mapped, and
        # rewriting a mapped file in place would kill it (SIGBUS), whatever the cache does
        (path.parent / "damaged").write_bytes(content)
        os.replace(path.parent / "damaged", path)

    if damage == "truncated":
        replace(lib, data[: len(data) // 2])
    elif damage == "flipped byte":
        middle = len(data) // 2
        replace(lib, data[:middle] + bytes([data[middle] ^ 0xFF]) + data[middle + 1:])
    elif damage == "bad record":
        record.write_text("{not json")
    elif damage == "record of another key":
        content = json.loads(record.read_text())
        record.write_text(json.dumps({**content, "key": "0" * 64}))
    else:
        lib.unlink()
    assert not compiled.cache_info().entries or not compiled.cache_info().entries[0].valid
    loads = []
    real_external = compiled.ca.external

    def spy(name, path, *args):
        loads.append(Path(path).read_bytes())
        return real_external(name, path, *args)

    monkeypatch.setattr(compiled.ca, "external", spy)
    _forget(monkeypatch)
    fc = compile_function(fn)
    assert _last_how(fn.name()) == "built"
    assert loads == [lib.read_bytes()] and loads[0] == data  # only the rebuilt (whole) library was loaded
    _assert_same_values(fn, fc)
    assert compiled.cache_info().entries[0].valid


_CHILD = textwrap.dedent("""
    import json, os, sys, time
    import casadi as ca, numpy as np
    from auv_symbolic import compiled

    ready, go = sys.argv[1], sys.argv[2]
    open(ready, "w").close()
    while not os.path.exists(go):
        time.sleep(0.01)
    x = ca.SX.sym("x", 40)
    y = x
    for k in range(60):  # large enough that two builds overlap
        y = ca.sin(y) * ca.cos(x * (k + 1)) + ca.sqrt(1 + y * y)
    fn = ca.Function("concurrent_probe", [x], [y], ["x"], ["y"])
    t = time.perf_counter()
    fc = compiled.compile_function(fn)
    seconds = time.perf_counter() - t
    arg = np.linspace(-1, 1, 40)
    same = bool(np.array_equal(np.array(fn(arg)), np.array(fc(arg))))
    ev = compiled.compile_events()[-1]
    print(json.dumps({"how": ev.how, "detail": ev.detail, "same": same, "seconds": seconds}))
""")


def _run_children(cache_root: Path, tmp_path: Path, count: int) -> list[dict]:
    script = tmp_path / "child.py"
    script.write_text(_CHILD)
    env = {**os.environ, "AUV_SYMBOLIC_CACHE_DIR": str(cache_root), "PYTHONPATH": str(ROOT)}
    env.pop("AUV_SYMBOLIC_CACHE", None)
    go = tmp_path / "go"
    if go.exists():
        go.unlink()
    ready = [tmp_path / f"ready{k}" for k in range(count)]
    procs = [subprocess.Popen([sys.executable, str(script), str(r), str(go)], cwd=ROOT, env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for r in ready]
    deadline = time.monotonic() + 120
    while not all(r.exists() for r in ready) and time.monotonic() < deadline:
        time.sleep(0.01)
    go.touch()  # both start building at once
    out = []
    for proc in procs:
        stdout, stderr = proc.communicate(timeout=600)
        assert proc.returncode == 0, stderr
        out.append(json.loads(stdout.strip().splitlines()[-1]))
    for r in ready:
        r.unlink()
    return out


def test_two_processes_building_the_same_entry_at_once_both_succeed(cache, tmp_path):
    results = _run_children(cache.parent, tmp_path, 2)
    assert all(r["same"] for r in results)
    # one built it; the other waited for the lock and loaded the finished entry
    assert sorted(r["how"] for r in results) == ["built", "loaded"], results
    assert len(list(cache.glob("*.so"))) == 1 and not list(cache.glob(".build-*"))
    assert compiled.cache_info().entries[0].valid


def test_a_second_process_loads_without_compiling(cache, tmp_path):
    (first,) = _run_children(cache.parent, tmp_path, 1)
    (second,) = _run_children(cache.parent, tmp_path, 1)
    assert first["how"] == "built" and second["how"] == "loaded" and second["detail"] == ""
    assert first["same"] and second["same"]


def test_cache_off_compiles_in_a_temporary_folder_and_jit_off_compiles_nothing(cache, monkeypatch):
    fn = _function()
    monkeypatch.setenv("AUV_SYMBOLIC_CACHE", "0")
    assert compiled.cache_dir() is None and compiled.cache_info().location is None
    _assert_same_values(fn, compile_function(fn))
    assert _last_how(fn.name()) == "built, not cached"
    assert not cache.exists()
    assert compile_function(fn, background=True) is None  # no cache: nothing to build for later
    monkeypatch.setenv("AUV_SYMBOLIC_JIT", "0")
    assert c_compiler() is None and compile_function(fn) is None


def test_mapaccum_mx_function_is_cached(cache, monkeypatch):
    """The simulator's kind of Function: an MX run of an SX step iterated by mapaccum."""
    x, t = ca.SX.sym("x", 2), ca.SX.sym("t")
    step = ca.Function("step", [x, t], [x + 0.01 * ca.vertcat(x[1], -ca.sin(x[0]) + ca.cos(t)), x[0] * t])
    a, tr = ca.MX.sym("a", 2), ca.MX.sym("tr", 1, 200)
    acc, out = step.mapaccum("steps", 200)(a, tr)
    run = ca.Function("run", [a, tr], [acc[:, -1], out])
    args = (np.array([0.3, -0.1]), np.linspace(0, 2, 200).reshape(1, -1))
    ref = [np.array(v) for v in run(*args)]
    fc = compile_function(run, flags=BIT_EXACT_FLAGS)
    assert all(np.array_equal(r, np.array(v)) for r, v in zip(ref, fc(*args)))
    _forget(monkeypatch)
    compile_function(run, flags=BIT_EXACT_FLAGS)
    assert _last_how("run") == "loaded"


def test_background_build_then_compiled_batches_with_the_same_bits(cache):
    from toy_models import toy_model
    from auv_symbolic.jacobians import jacobian_kernel, linearise_arrays

    model = toy_model(tau=0.1)
    rng = np.random.default_rng(0)
    x = rng.normal(scale=0.1, size=(37, 12)) + np.eye(12)[6]
    u = np.zeros((37, model.n_inputs))
    first = linearise_arrays(model, x, u)
    assert first.method == "casadi-sx-vm"  # nothing cached: the VM now, the build in the background
    assert _last_how("linearisation") == "pending"
    for builder in list(compiled._PENDING.values()):  # a detached process
        builder.wait(600)
    second = linearise_arrays(model, x, u)
    assert second.method == "casadi-jit-c"
    for k in ("A0", "A1", "B", "D"):
        assert np.array_equal(getattr(first, k), getattr(second, k))
    # batch sizes of the size classes already used build no new map
    kernel = jacobian_kernel(model)
    for n in (1, 5, 16, 33, 64):
        assert np.array_equal(linearise_arrays(model, x[:1].repeat(n, 0), u[:1].repeat(n, 0)).A0[-1], second.A0[0])
    built = kernel.built_maps()
    assert {size for size, jit in built if jit} == {16, 64}
    for n in (20, 3, 50, 7, 2):
        linearise_arrays(model, x[:n], u[:n])
    assert kernel.built_maps() == built


def test_a_function_filed_by_recipe_loads_without_being_built(cache, monkeypatch):
    fn = _function()
    key = compiled.recipe_key("cached_probe, scale 1.0")
    assert key != compiled.recipe_key("cached_probe, scale 2.0") != compiled.recipe_key("cached_probe, scale 1.0",
                                                                                        FAST_FLAGS)
    assert compiled.load_compiled(key, fn.name()) is None  # nothing filed yet, nothing built
    assert not list(cache.glob("*.so"))
    compile_function(fn, key=key)
    _forget(monkeypatch)
    fc = compiled.load_compiled(key, fn.name())
    _assert_same_values(fn, fc)
    monkeypatch.setattr(compiled, "CASADI_VERSION", "99.0.0")  # another CasADi: another key, nothing to load
    _forget(monkeypatch)
    assert compiled.load_compiled(compiled.recipe_key("cached_probe, scale 1.0"), fn.name()) is None
    assert len(compiled.package_fingerprint()) == 64


def test_a_background_build_finishes_after_its_process_exits(cache, tmp_path):
    """A short script that asks for a small batch starts the kernel's build and exits: the detached
    builder still puts the entry in the cache, and the next process runs compiled code."""
    script = tmp_path / "short.py"
    script.write_text(textwrap.dedent("""
        import sys
        import numpy as np
        sys.path.insert(0, sys.argv[1])
        from toy_models import toy_model
        from auv_symbolic.jacobians import linearise_arrays
        model = toy_model(tau=0.1)
        x = np.tile(np.eye(12)[6], (5, 1))
        print(linearise_arrays(model, x, np.zeros((5, model.n_inputs))).method)
    """))
    env = {**os.environ, "AUV_SYMBOLIC_CACHE_DIR": str(cache.parent), "PYTHONPATH": str(ROOT)}
    run = lambda: subprocess.run([sys.executable, str(script), str(ROOT / "tests")], cwd=ROOT, env=env,  # noqa: E731
                                 capture_output=True, text=True, timeout=600)
    first = run()
    assert first.returncode == 0, first.stderr
    assert first.stdout.split() == ["casadi-sx-vm"]
    deadline = time.monotonic() + 600
    while not list(cache.glob("*.so")) and time.monotonic() < deadline:
        time.sleep(0.2)
    while list(cache.glob(".source-*")) and time.monotonic() < deadline:  # the builder cleans up last
        time.sleep(0.2)
    assert len(list(cache.glob("*.so"))) == 1 and not list(cache.glob(".build-*"))
    second = run()
    assert second.stdout.split() == ["casadi-jit-c"], second.stderr


def test_the_symbolic_kernel_is_read_back_from_the_cache_with_the_same_bits(cache, monkeypatch):
    """The Jacobian kernel's serialised Function is stored once per machine; a new model object (as in
    a new process) reads it back instead of differentiating, and evaluates to the same bits."""
    from toy_models import toy_model
    import auv_symbolic.jacobians as jac

    built = []
    real = jac._kernel_from_graph
    monkeypatch.setattr(jac, "_kernel_from_graph", lambda f: built.append(1) or real(f))
    first = jac.jacobian_kernel(toy_model(tau=0.1))
    second = jac.jacobian_kernel(toy_model(tau=0.1))  # another object: nothing cached in memory
    assert len(built) == 1 and second is not first
    assert np.array_equal(first.rows, second.rows) and np.array_equal(first.cols, second.cols)
    rng = np.random.default_rng(4)
    for _ in range(5):
        point = [rng.normal(size=12), rng.normal(size=12), rng.normal(size=first.n_u), rng.normal(size=first.n_w)]
        assert np.array_equal(np.array(first.fn(*point)), np.array(second.fn(*point)))
    # a damaged entry is rebuilt, never read
    (text,) = cache.glob("*.txt")
    text.write_bytes(text.read_bytes()[:-10])
    jac.jacobian_kernel(toy_model(tau=0.1))
    assert len(built) == 2 and compiled.cache_info().entries[0].valid


def test_cache_command_info_and_clear(cache, capsys):
    from auv_symbolic.cli import main

    compile_function(_function())
    assert main(["cache", "info"]) == 0
    out = capsys.readouterr().out
    assert str(cache) in out and "AUV_SYMBOLIC_CACHE_DIR" in out and "cached_probe" in out and " ok" in out
    assert main(["cache", "info", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["location"] == str(cache) and len(info["entries"]) == 1 and info["entries"][0]["valid"]
    assert main(["cache", "clear"]) == 0
    assert "removed 1 compiled entry" in capsys.readouterr().out
    assert compiled.cache_info().entries == ()
