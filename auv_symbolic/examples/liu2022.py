"""The numerical example of Liu, Xu, Yang and Zhao (IEEE Access 2022, §V), reproduced.

Data (paper §V): ``A0 = [[-0.5940, 1.0597], [-3.9403, -0.3960]]``,
``A1 = [[0, 2], [2, 0]]``, ``B = [0; 3]``, ``D = [[0.2, 0.3], [0.5, 1]]``,
``tau = 0.1 s``, ``C = [1, 0]``, ``R = 1``, ``Q = I``,
``G = [[-0.5, 0.4], [-0.1, 0]]`` (asymptotically stable exosystem, ``H = I``).

What the equations give (``python -m auv_symbolic.examples.liu2022``)::

    A  = [[-1.2815, 3.2620], [-2.0141, 0.0285]]   eig A = -0.6265 +- 2.4781j
    P  = [[ 0.3069, 0.0478], [ 0.0478, 0.3850]]   (eq. 24, relative residual ~1e-16)
    P1 = [[-0.0081, -0.0443], [ 0.0426, 0.0791]]  (eq. 25, relative residual ~1e-16)
    K  = [[0.1435, 1.1550]],  K_w = [[0.1278, 0.2374]]

The paper prints ``P = [[1.2826, 0.2403], [0.2403, 0.4056]]`` and
``P1 = [[-0.1384, -0.2723], [-0.0886, -0.2152]]``. **They do not satisfy
eqs (24)-(25)**: with the paper's own ``A`` the printed P leaves a CARE
residual of max-entry 3.77 (the terms are of size ~1), and the printed
(P, P1) leave a Sylvester residual of max-entry 1.82. No reading below
reproduces them, and a least-squares search shows that *no* matrix ``A``
whatsoever makes the printed P and P1 satisfy (24) and (25) together
(with B, D, G, Q, R as printed): the best ``A`` leaves a residual norm of
1.43 (Sylvester as printed) or 1.28 (untransposed), far above the 1e-3
that 4-digit rounding could explain. The printed values are therefore not
the solution of the printed equations for the printed data, under any
choice of A.

Plausible readings (``readings_table()``; max|dP|, max|dP1| are the
largest entry differences from the printed values; "CARE res." and
"Sylv. res." are the max-entry residuals the *printed* P and (P, P1) leave
in that reading's equations):

<!-- readings-table -->
| reading | P | P1 | max abs dP | max abs dP1 | CARE res. (printed P) | Sylv. res. (printed P, P1) |
| --- | --- | --- | --- | --- | --- | --- |
| paper: A = A0 + e^{-tau A} A1 (Newton), Q = I, R = 1 | [0.3069 0.0478; 0.0478 0.3850] | [-0.0081 -0.0443; 0.0426 0.0791] | 0.9757 | 0.2943 | 3.7750 | 1.8175 |
| A0 in place of A | [0.9840 -0.0220; -0.0220 0.2844] | [0.0224 -0.0476; 0.0444 0.0829] | 0.2986 | 0.2981 | 2.9371 | 2.0448 |
| A0 + A1 in place of A | [0.4030 0.1075; 0.1075 0.3874] | [0.0002 -0.0346; 0.0473 0.0857] | 0.8796 | 0.3009 | 2.0223 | 1.6144 |
| A0 - A1 in place of A | [3.0378 -1.0418; -1.0418 0.5311] | [0.0695 0.0343; -0.0021 0.0358] | 1.7552 | 0.3066 | 4.7305 | 2.4752 |
| A = A0 + e^{+tau A} A1 (sign of the exponent) | [0.5242 0.1672; 0.1672 0.3904] | [0.0086 -0.0245; 0.0509 0.0897] | 0.7584 | 0.3049 | 1.8864 | 1.5061 |
| A = A0 + e^{-tau A0} A1 (one fixed-point step) | [0.3925 0.0796; 0.0796 0.4583] | [-0.0072 -0.0532; 0.0508 0.0908] | 0.8901 | 0.3060 | 2.5253 | 1.6666 |
| A^T in place of A (transposed convention) | [0.4578 0.0276; 0.0276 0.3174] | [0.0660 0.1582; 0.0093 0.0038] | 0.8248 | 0.4305 | 2.4385 | 1.7701 |
| Q = C^T C (output weight) | [0.2387 0.0815; 0.0815 0.2463] | [-0.0083 -0.0390; 0.0390 0.0727] | 1.0439 | 0.2879 | 3.7750 | 1.8175 |
| R = 2 | [0.3477 0.0262; 0.0262 0.5165] | [-0.0236 -0.0903; 0.0627 0.1111] | 0.9349 | 0.3263 | 3.5151 | 1.5848 |
| R = 0.5 | [0.2792 0.0564; 0.0564 0.2773] | [0.0014 -0.0139; 0.0273 0.0523] | 1.0034 | 0.2675 | 4.2947 | 2.2829 |
| B = [0; 1] | [0.4760 -0.0554; -0.0554 0.8282] | [-0.0734 -0.2200; 0.1125 0.1736] | 0.8066 | 0.3888 | 3.3130 | 1.4038 |
| Sylvester without transpose: (A - BK) P1 + P1 G + P D = 0 | [0.3069 0.0478; 0.0478 0.3850] | [0.0622 0.1523; 0.0125 0.0093] | 0.9757 | 0.4246 | 3.7750 | 2.3590 |
| Sylvester with + sign flipped: (A - BK)^T P1 + P1 G - P D = 0 | [0.3069 0.0478; 0.0478 0.3850] | [0.0081 0.0443; -0.0426 -0.0791] | 0.9757 | 0.3166 | 3.7750 | 0.6219 |
| Sylvester with G^T: (A - BK)^T P1 + P1 G^T + P D = 0 | [0.3069 0.0478; 0.0478 0.3850] | [-0.0197 -0.0386; 0.0429 0.0783] | 0.9757 | 0.2935 | 3.7750 | 1.8867 |
| P1 from the printed P (paper's A, eq. 25 as printed) | [1.2826 0.2403; 0.2403 0.4056] | [0.0269 0.0097; 0.0785 0.1493] | 0.0000 | 0.3645 | 3.7750 | 1.8175 |
| printed values | [1.2826 0.2403; 0.2403 0.4056] | [-0.1384 -0.2723; -0.0886 -0.2152] | 0.0000 | 0.0000 | 3.7750 | 1.8175 |
<!-- /readings-table -->

The closest P (A0 in place of A, max|dP| = 0.30) is still far off, and no
reading comes within 0.26 of the printed P1 (the closest, R = 0.5, is
0.27 away); every P1 the equations give is an order of magnitude smaller
than the printed one. Figures: ``python -m
auv_symbolic.examples.liu2022`` prints all of the above; ``tests/test_liu2022.py``
checks that this table is what the code computes.

Other notes: the paper states ``x~(0) = x(0)`` (eq. 20), true for the zero
history it simulates; the characteristic roots of the open-loop delay
system besides ``eig A`` (rightmost: -26.08, -32.34 +- 40.70j, ...) are not
moved by the law (see :func:`auv_symbolic.design_law`).
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import scipy.linalg as sla

from ..linear.delay_free import delay_free
from ..linear.model import LinearDelayModel
from ..linear.roots import characteristic_roots
from ..disturbance import Exosystem
from ..gains import SuppressionLaw, design_law

A0 = np.array([[-0.5940, 1.0597], [-3.9403, -0.3960]])
A1 = np.array([[0.0, 2.0], [2.0, 0.0]])
B = np.array([[0.0], [3.0]])
D = np.array([[0.2, 0.3], [0.5, 1.0]])
C = np.array([[1.0, 0.0]])
TAU = 0.1
Q = np.eye(2)
R = np.eye(1)
G = np.array([[-0.5, 0.4], [-0.1, 0.0]])
X0 = np.zeros(2)
#: the initial exosystem states of the paper's Figs 3-6 (the same value in both states)
W0_VALUES = (-10.0, -2.0, 1.0, 10.0, 30.0)
P_PRINTED = np.array([[1.2826, 0.2403], [0.2403, 0.4056]])
P1_PRINTED = np.array([[-0.1384, -0.2723], [-0.0886, -0.2152]])

for _arr in (A0, A1, B, D, C, Q, R, G, X0, P_PRINTED, P1_PRINTED):
    _arr.setflags(write=False)


def model(tau: float = TAU) -> LinearDelayModel:
    """The paper's delay model (eq. 14 with the §V data).

    Examples
    --------
    >>> model().n_states
    2
    """
    return LinearDelayModel(A0=A0, A1=A1, B=B, D=D, C=C, tau=tau, state_names=("x1", "x2"),
                            input_names=("u",), disturbance_names=("w1", "w2"), output_names=("y",),
                            info={"source": "Liu et al., IEEE Access 10 (2022), Section V"})


def exosystem() -> Exosystem:
    """The paper's exosystem ``w' = G w`` with ``H = I`` and ``w0 = (1, 1)``."""
    return Exosystem(G=G, state_names=("w1", "w2"), w0=np.ones(2))


def design() -> SuppressionLaw:
    """The law of the paper's example, by :func:`auv_symbolic.design_law`.

    Examples
    --------
    >>> design().K.round(4)
    array([[0.1435, 1.155 ]])
    """
    return design_law(delay_free(model()), Q=Q, R=R, exosystem=exosystem())


def _care(A, Bm, Qm, Rm):
    return sla.solve_continuous_are(A, Bm, Qm, Rm)


#: readings of eq. (25), ``L P1 + P1 M + sign P D = 0``: (L = (A - BK)^T?, M = G^T?, sign)
_SYLVESTER_READINGS = {"paper": (True, False, 1.0), "no-transpose": (False, False, 1.0),
                       "sign": (True, False, -1.0), "G^T": (True, True, 1.0)}


def _sylvester_terms(A, Bm, Rm, P, conv: str):
    if conv not in _SYLVESTER_READINGS:
        raise ValueError(f"unknown reading {conv!r} of eq. (25); one of {sorted(_SYLVESTER_READINGS)}")
    transpose_acl, transpose_g, sign = _SYLVESTER_READINGS[conv]
    Acl = A - Bm @ np.linalg.solve(Rm, Bm.T @ P)
    return (Acl.T if transpose_acl else Acl), (G.T if transpose_g else G), sign * (P @ D)


def _sylvester(A, Bm, Rm, P, conv: str = "paper"):
    L, M, PD = _sylvester_terms(A, Bm, Rm, P, conv)
    return sla.solve_sylvester(L, M, -PD)


def _sylvester_res(A, Bm, Rm, P, P1, conv: str = "paper") -> float:
    L, M, PD = _sylvester_terms(A, Bm, Rm, P, conv)
    return float(np.abs(L @ P1 + P1 @ M + PD).max())


def _care_res(A, Bm, Qm, Rm, P) -> float:
    return float(np.abs(A.T @ P + P @ A - P @ Bm @ np.linalg.solve(Rm, Bm.T) @ P + Qm).max())


def _fixed(sign: float) -> np.ndarray:
    """Solution of ``A = A0 + e^{sign tau A} A1`` by the (contracting) fixed point."""
    X = A0 + A1
    for _ in range(200):
        X = A0 + sla.expm(sign * TAU * X) @ A1
    return X


def readings() -> list[dict[str, Any]]:
    """P and P1 under the paper's reading and the plausible alternatives.

    Returns
    -------
    list of dict
        ``label``, ``P``, ``P1``, ``dP``, ``dP1`` (max-entry differences
        from the printed values), ``care_res_printed``,
        ``sylvester_res_printed`` (max-entry residuals the printed values
        leave in this reading's equations).
    """
    A = np.asarray(delay_free(model()).A)
    rows = []

    def add(label, Am, Bm=B, Qm=Q, Rm=R, conv="paper", P=None):
        P = _care(Am, Bm, Qm, Rm) if P is None else P
        P1 = _sylvester(Am, Bm, Rm, P, conv)
        rows.append({
            "label": label, "P": P, "P1": P1,
            "dP": float(np.abs(P - P_PRINTED).max()), "dP1": float(np.abs(P1 - P1_PRINTED).max()),
            "care_res_printed": _care_res(Am, Bm, Qm, Rm, P_PRINTED),
            "sylvester_res_printed": _sylvester_res(Am, Bm, Rm, P_PRINTED, P1_PRINTED, conv),
        })

    add("paper: A = A0 + e^{-tau A} A1 (Newton), Q = I, R = 1", A)
    add("A0 in place of A", A0)
    add("A0 + A1 in place of A", A0 + A1)
    add("A0 - A1 in place of A", A0 - A1)
    add("A = A0 + e^{+tau A} A1 (sign of the exponent)", _fixed(+1.0))
    add("A = A0 + e^{-tau A0} A1 (one fixed-point step)", A0 + sla.expm(-TAU * A0) @ A1)
    add("A^T in place of A (transposed convention)", A.T)
    add("Q = C^T C (output weight)", A, Qm=C.T @ C)
    add("R = 2", A, Rm=2.0 * R)
    add("R = 0.5", A, Rm=0.5 * R)
    add("B = [0; 1]", A, Bm=B / 3.0)
    add("Sylvester without transpose: (A - BK) P1 + P1 G + P D = 0", A, conv="no-transpose")
    add("Sylvester with + sign flipped: (A - BK)^T P1 + P1 G - P D = 0", A, conv="sign")
    add("Sylvester with G^T: (A - BK)^T P1 + P1 G^T + P D = 0", A, conv="G^T")
    add("P1 from the printed P (paper's A, eq. 25 as printed)", A, P=P_PRINTED)
    rows.append({"label": "printed values", "P": P_PRINTED, "P1": P1_PRINTED, "dP": 0.0, "dP1": 0.0,
                 "care_res_printed": _care_res(A, B, Q, R, P_PRINTED),
                 "sylvester_res_printed": _sylvester_res(A, B, R, P_PRINTED, P1_PRINTED)})
    return rows


def _m(M) -> str:
    M = np.asarray(M)
    return "[" + "; ".join(" ".join(f"{v:.4f}" for v in row) for row in M) + "]"


def readings_table() -> str:
    """The readings as a markdown table (the one in this module's docstring).

    Examples
    --------
    >>> readings_table().splitlines()[0].startswith("| reading")
    True
    """
    head = ("| reading | P | P1 | max abs dP | max abs dP1 | CARE res. (printed P) | "
            "Sylv. res. (printed P, P1) |\n| --- | --- | --- | --- | --- | --- | --- |")
    lines = [head]
    for r in readings():
        lines.append(f"| {r['label']} | {_m(r['P'])} | {_m(r['P1'])} | {r['dP']:.4f} | {r['dP1']:.4f} | "
                     f"{r['care_res_printed']:.4f} | {r['sylvester_res_printed']:.4f} |")
    return "\n".join(lines).replace("-0.0000", "0.0000")


def best_consistent_A() -> dict[str, Any]:
    """Least-squares search for any ``A`` making the printed P, P1 satisfy (24) and (25).

    Both equations are linear in ``A`` once P and P1 are fixed
    (``A^T P + P A = P B R^-1 B^T P - Q`` and
    ``A^T P1 = K^T B^T P1 - P1 G - P D``), so the best ``A`` is a 4-unknown
    least-squares problem over 8 equations (7 independent). A residual at
    the level of the 4-digit rounding (~1e-3) would mean some A exists.

    Returns
    -------
    dict
        For ``"transposed"`` (eq. 25 as printed) and ``"untransposed"``:
        ``A`` (the minimiser) and ``residual`` (its 2-norm).
    """
    P, P1 = P_PRINTED, P1_PRINTED
    K = np.linalg.solve(R, B.T @ P)
    out = {}
    for conv in ("transposed", "untransposed"):
        rows, rhs = [], []
        S = P @ B @ np.linalg.solve(R, B.T) @ P - Q
        for i, j in itertools.product(range(2), range(2)):
            r = np.zeros((2, 2))
            for k in range(2):
                r[k, i] += P[k, j]
                r[k, j] += P[i, k]
            rows.append(r.ravel())
            rhs.append(S[i, j])
        T = (K.T @ B.T @ P1 if conv == "transposed" else B @ K @ P1) - P1 @ G - P @ D
        for i, j in itertools.product(range(2), range(2)):
            r = np.zeros((2, 2))
            for k in range(2):
                if conv == "transposed":
                    r[k, i] += P1[k, j]
                else:
                    r[i, k] += P1[k, j]
            rows.append(r.ravel())
            rhs.append(T[i, j])
        M, h = np.array(rows), np.array(rhs)
        x = np.linalg.lstsq(M, h, rcond=None)[0]
        out[conv] = {"A": x.reshape(2, 2), "residual": float(np.linalg.norm(M @ x - h))}
    return out


def reproduce() -> dict[str, Any]:
    """Everything the example computes, as a dictionary of arrays and numbers.

    Returns
    -------
    dict
        ``A``, ``newton_iterations``, ``newton_method``, ``A_residual``,
        ``residual_history``, ``eigenvalues_A``, ``eigenvalue_root_index``,
        ``P``, ``P1``, ``K``, ``K_w``, ``care_residual``,
        ``sylvester_residual``, ``closed_loop_eigenvalues``, ``roots``
        (rightmost open-loop characteristic roots), ``uncontrolled_roots``,
        ``printed_P_care_residual``, ``printed_P1_sylvester_residual``
        (max-entry, with the paper's A), ``best_consistent_A``.

    Examples
    --------
    >>> out = reproduce()
    >>> out["newton_iterations"] <= 10
    True
    """
    dfree = delay_free(model())
    law = design_law(dfree, Q=Q, R=R, exosystem=exosystem())
    roots = characteristic_roots(dfree.model, count=10)
    A = np.asarray(dfree.A)
    return {
        "A": A, "newton_iterations": dfree.iterations, "newton_method": dfree.method,
        "A_residual": dfree.residual, "residual_history": list(dfree.residual_history),
        "eigenvalues_A": dfree.eigenvalues, "eigenvalue_check": dfree.eigenvalue_check,
        "eigenvalue_root_index": dfree.match_roots(roots),
        "P": law.P, "P1": law.P1, "K": law.K, "K_w": law.K_w,
        "care_residual": law.care_residual, "sylvester_residual": law.sylvester_residual,
        "closed_loop_eigenvalues": law.closed_loop_eigenvalues, "roots": np.asarray(roots.roots),
        "uncontrolled_roots": law.uncontrolled_roots,
        "printed_P_care_residual": _care_res(A, B, Q, R, P_PRINTED),
        "printed_P1_sylvester_residual": _sylvester_res(A, B, R, P_PRINTED, P1_PRINTED),
        "best_consistent_A": best_consistent_A(),
        "contraction": dict(dfree.contraction),
    }


def main() -> None:  # pragma: no cover - printing only
    """Print the reproduction (``python -m auv_symbolic.examples.liu2022``)."""
    np.set_printoptions(precision=6, suppress=True)
    out = reproduce()
    for key, value in out.items():
        print(f"{key}:\n{value}\n")
    print(readings_table())


if __name__ == "__main__":  # pragma: no cover
    main()
