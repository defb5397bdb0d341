"""CasADi Functions compiled to C: one place for the compiler, the flags and the build.

The Jacobian kernel (:mod:`auv_symbolic.jacobians`) and the simulator's run
(:mod:`auv_symbolic.simulate.runs`) compile their Functions here. A compiled
Function is loaded from a shared object in a private temporary folder, which
is removed as soon as the library is loaded (a loaded library needs no file on
POSIX; forked workers never run atexit handlers).

``AUV_SYMBOLIC_JIT=0`` (or ``false``, ``no``, ``off``) disables compilation:
every caller then runs CasADi's virtual machine, which gives the same results.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from typing import Sequence

import casadi as ca
import numpy as np

__all__ = ["c_compiler", "compile_function", "BIT_EXACT_FLAGS", "FAST_FLAGS"]

#: no fast-math and no FMA contraction: the compiled code performs the same IEEE operations in
#: the same order as CasADi's SX virtual machine, so its results are bit-identical
BIT_EXACT_FLAGS: tuple[str, ...] = ("-O2", "-fno-fast-math", "-ffp-contract=off")
#: the compiler's defaults at -O2 (FMA contraction allowed: results may differ from the VM by round-off)
FAST_FLAGS: tuple[str, ...] = ("-O2",)


def c_compiler() -> str | None:
    """The C compiler used (``$CC``, gcc or cc on the PATH), or None; ``AUV_SYMBOLIC_JIT=0`` disables it."""
    if os.environ.get("AUV_SYMBOLIC_JIT", "1").strip().lower() in ("0", "false", "no", "off"):
        return None
    for cand in (os.environ.get("CC"), "gcc", "cc"):
        if cand and shutil.which(cand):
            return shutil.which(cand)
    return None


def compile_function(fn: ca.Function, *, flags: Sequence[str] = BIT_EXACT_FLAGS) -> ca.Function | None:
    """``fn`` compiled to C and loaded, with the same inputs, outputs and names.

    Parameters
    ----------
    fn : casadi.Function
        An SX or MX Function.
    flags : sequence of str
        Compiler flags; :data:`BIT_EXACT_FLAGS` (default) keeps the virtual machine's bits.

    Returns
    -------
    casadi.Function or None
        None when there is no C compiler (or ``AUV_SYMBOLIC_JIT=0``) or the build fails:
        the caller falls back to ``fn`` itself.
    """
    cc = c_compiler()
    if cc is None:
        return None
    folder = tempfile.mkdtemp(prefix="auv_symbolic_jit_")
    atexit.register(shutil.rmtree, folder, True)
    sym = ca.SX.sym if fn.is_a("SXFunction") else ca.MX.sym
    args = [sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
    # the folder is removed by us, not by CasADi (whose cleanup would run after atexit and warn
    # about files already gone)
    opts = {"jit": True, "compiler": "shell", "jit_cleanup": False, "jit_temp_suffix": True,
            "jit_name": fn.name(),  # placed in jit_options["directory"]
            "jit_options": {"compiler": cc, "flags": list(flags), "directory": folder + os.sep,
                            "verbose": False, "cleanup": False}}
    try:
        res = fn(*args)
        res = list(res) if isinstance(res, (list, tuple)) else [res]
        out = ca.Function(f"{fn.name()}_jit", args, res, fn.name_in(), fn.name_out(), opts)
        out(*[np.zeros(fn.sparsity_in(i).shape) for i in range(fn.n_in())])
    except Exception:  # no working toolchain: the virtual machine is always there
        shutil.rmtree(folder, True)
        return None
    if os.name == "posix":  # the library is loaded
        shutil.rmtree(folder, True)
    return out
