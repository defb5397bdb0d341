"""Complex-step Jacobians of a CasADi SX ``Function``, independent of CasADi's AD.

CasADi evaluates in real arithmetic only, so this module replays the
function's instruction list (``Function.instruction_id`` and friends) in numpy
complex arithmetic. ``Im f(x + i h e_j) / h`` is then the j-th column of the
Jacobian with no subtractive cancellation, so with ``h = 1e-20`` the result is
exact to round-off (about 1e-16 relative). It is the reference the exact
Jacobians of :mod:`auv_symbolic.jacobians` are checked against.

Non-analytic operations (``fabs``, ``sign``, comparisons, ``if_else``,
``fmin``/``fmax``, ``atan2``, ``floor``) are extended to complex arguments by
their first-order expansion about the real part, which is all the complex step
needs. Only SX functions (or MX functions that ``expand()``) are supported.
"""

from __future__ import annotations

from typing import Sequence

import casadi as ca
import numpy as np

_H = 1e-20


def _re(z):
    return np.real(z)


def _atan2(y, x):
    yr, xr = _re(y), _re(x)
    return np.arctan2(yr, xr) + 1j * (xr * np.imag(y) - yr * np.imag(x)) / (xr * xr + yr * yr)


def _fabs(z):
    return z * np.sign(_re(z))


_BINARY = {
    ca.OP_ADD: lambda a, b: a + b,
    ca.OP_SUB: lambda a, b: a - b,
    ca.OP_MUL: lambda a, b: a * b,
    ca.OP_DIV: lambda a, b: a / b,
    ca.OP_POW: lambda a, b: a ** b,
    ca.OP_CONSTPOW: lambda a, b: a ** b,
    ca.OP_LT: lambda a, b: (_re(a) < _re(b)).astype(float),
    ca.OP_LE: lambda a, b: (_re(a) <= _re(b)).astype(float),
    ca.OP_EQ: lambda a, b: (_re(a) == _re(b)).astype(float),
    ca.OP_NE: lambda a, b: (_re(a) != _re(b)).astype(float),
    ca.OP_AND: lambda a, b: ((_re(a) != 0) & (_re(b) != 0)).astype(float),
    ca.OP_OR: lambda a, b: ((_re(a) != 0) | (_re(b) != 0)).astype(float),
    ca.OP_IF_ELSE_ZERO: lambda c, x: np.where(_re(c) != 0, x, 0.0),
    ca.OP_FMIN: lambda a, b: np.where(_re(a) <= _re(b), a, b),
    ca.OP_FMAX: lambda a, b: np.where(_re(a) >= _re(b), a, b),
    ca.OP_ATAN2: _atan2,
    ca.OP_HYPOT: lambda a, b: np.sqrt(a * a + b * b),
    ca.OP_COPYSIGN: lambda a, b: _fabs(a) * np.where(_re(b) < 0, -1.0, 1.0),
}

_UNARY = {
    ca.OP_NEG: lambda a: -a,
    ca.OP_ASSIGN: lambda a: a,
    ca.OP_SQ: lambda a: a * a,
    ca.OP_TWICE: lambda a: 2.0 * a,
    ca.OP_INV: lambda a: 1.0 / a,
    ca.OP_SQRT: np.sqrt,
    ca.OP_EXP: np.exp,
    ca.OP_LOG: np.log,
    ca.OP_EXPM1: np.expm1,
    ca.OP_LOG1P: np.log1p,
    ca.OP_SIN: np.sin,
    ca.OP_COS: np.cos,
    ca.OP_TAN: np.tan,
    ca.OP_ASIN: np.arcsin,
    ca.OP_ACOS: np.arccos,
    ca.OP_ATAN: np.arctan,
    ca.OP_SINH: np.sinh,
    ca.OP_COSH: np.cosh,
    ca.OP_TANH: np.tanh,
    ca.OP_ASINH: np.arcsinh,
    ca.OP_ACOSH: np.arccosh,
    ca.OP_ATANH: np.arctanh,
    ca.OP_FABS: _fabs,
    ca.OP_SIGN: lambda a: np.sign(_re(a)).astype(float),
    ca.OP_NOT: lambda a: (_re(a) == 0).astype(float),
    ca.OP_FLOOR: lambda a: np.floor(_re(a)),
    ca.OP_CEIL: lambda a: np.ceil(_re(a)),
}


def evaluate_complex(f: ca.Function, args: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Evaluate the SX function ``f`` on complex arguments, batched.

    Parameters
    ----------
    f : casadi.Function
        An SX function (MX functions are expanded) with dense column-vector inputs.
    args : sequence of (n_i, K) complex arrays
        One array per input of ``f``; K evaluations run at once.

    Returns
    -------
    list of (m_j, K) complex arrays, one per output (dense).
    """
    if not f.is_a("SXFunction"):
        f = f.expand()
    args = [np.asarray(a, dtype=complex) for a in args]
    K = args[0].shape[1]
    work: list = [None] * f.sz_w()
    outs = [np.zeros((f.size1_out(j) * f.size2_out(j), K), dtype=complex) for j in range(f.n_out())]
    out_rows = [np.asarray(f.sparsity_out(j).find(), dtype=int) for j in range(f.n_out())]
    in_rows = [np.asarray(f.sparsity_in(j).find(), dtype=int) for j in range(f.n_in())]
    for k in range(f.n_instructions()):
        op = f.instruction_id(k)
        o = f.instruction_output(k)
        i = f.instruction_input(k)
        if op == ca.OP_CONST:
            work[o[0]] = np.full(K, f.instruction_constant(k), dtype=complex)
        elif op == ca.OP_INPUT:
            work[o[0]] = args[i[0]][in_rows[i[0]][i[1]]]
        elif op == ca.OP_OUTPUT:
            outs[o[0]][out_rows[o[0]][o[1]]] = work[i[0]]
        elif op in _BINARY:
            work[o[0]] = _BINARY[op](work[i[0]], work[i[1]]) + 0j
        elif op in _UNARY:
            work[o[0]] = _UNARY[op](work[i[0]]) + 0j
        else:
            raise NotImplementedError(f"complex step: CasADi operation {op} is not supported")
    return outs


def complex_step_jacobians(f: ca.Function, points: Sequence[np.ndarray], h: float = _H) -> np.ndarray:
    """Jacobian of output 0 of ``f`` with respect to all its inputs, by complex step, at N points.

    Parameters
    ----------
    f : casadi.Function
        SX function with dense column-vector inputs.
    points : sequence of (N, n_i) arrays
        The real evaluation points, one array per input (a 1-D array is one point).
    h : float
        Imaginary step; tiny, since there is no cancellation.

    Returns
    -------
    (N, m, sum n_i) ndarray
        ``d out0 / d [in_0, in_1, ...]`` at every point, inputs side by side.
    """
    pts = [np.atleast_2d(np.asarray(p, dtype=float)) for p in points]
    sizes = [a.shape[1] for a in pts]
    total, N = sum(sizes), pts[0].shape[0]
    args, col = [], 0
    for a, n in zip(pts, sizes):
        big = np.repeat(a.T[:, :, None], total, axis=2).astype(complex)  # (n, N, total)
        big[np.arange(n), :, col + np.arange(n)] += 1j * h
        args.append(big.reshape(n, N * total))
        col += n
    out = evaluate_complex(f, args)[0]
    m = out.shape[0]
    return np.transpose(np.imag(out.reshape(m, N, total)) / h, (1, 0, 2))
