"""Reference solutions for the simulator tests: the paper's example (§V) with
its law built here with scipy, and the method of steps at tight tolerance."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import scipy.linalg as sl
from scipy.integrate import solve_ivp

A0 = np.array([[-0.5940, 1.0597], [-3.9403, -0.3960]])
A1 = np.array([[0.0, 2.0], [2.0, 0.0]])
B = np.array([[0.0], [3.0]])
D = np.array([[0.2, 0.3], [0.5, 1.0]])
C = np.array([[1.0, 0.0]])
TAU = 0.1
G = np.array([[-0.5, 0.4], [-0.1, 0.0]])


def delay_free_A(A0, A1, tau, tol=1e-14):
    """Newton on F(A) = A - A0 - expm(-tau A) A1 = 0 (Frechet derivative by expm_frechet)."""
    n = A0.shape[0]
    A = A0 + A1
    for _ in range(50):
        E = sl.expm(-tau * A)
        F = A - A0 - E @ A1
        if np.max(np.abs(F)) < tol:
            return A
        J = np.zeros((n * n, n * n))
        for k in range(n * n):
            dA = np.zeros(n * n)
            dA[k] = 1.0
            dA = dA.reshape(n, n)
            dE = sl.expm_frechet(-tau * A, -tau * dA, compute_expm=False)
            J[:, k] = (dA - dE @ A1).reshape(-1)
        A = A - np.linalg.solve(J, F.reshape(-1)).reshape(n, n)
    raise RuntimeError("delay-free A did not converge")


def make_law(A0=A0, A1=A1, B=B, D=D, tau=TAU, G=G, Q=None, R=None, state_names=None, input_names=None):
    """The paper's law, duck-typed like SuppressionLaw (the attributes of simulate.base.LawProtocol)."""
    n = A0.shape[0]
    Q = np.eye(n) if Q is None else Q
    R = np.eye(B.shape[1]) if R is None else R
    A = delay_free_A(A0, A1, tau) if tau > 0 else A0 + A1
    P = sl.solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ P)
    P1 = sl.solve_sylvester((A - B @ K).T, G, -P @ D)
    K_w = np.linalg.solve(R, B.T @ P1)
    exo = SimpleNamespace(G=G, H=None, disturbance_names=None, w0=None)
    return SimpleNamespace(K=K, K_w=K_w, A=A, A1=A1, tau=tau, P=P, P1=P1, exosystem=exo,
                           state_names=state_names, input_names=input_names, disturbance_names=None,
                           position_frame="ned")


def closed_form_xtilde(law, B, D, G, w0, t):
    """x_tilde and w from expm of the augmented system (zero history: x_tilde(0) = x(0) = 0)."""
    n, m = law.A.shape[0], G.shape[0]
    M = np.block([[law.A - B @ law.K, D - B @ law.K_w], [np.zeros((m, n)), G]])
    z0 = np.concatenate([np.zeros(n), w0])
    Z = np.array([sl.expm(M * ti) @ z0 for ti in np.atleast_1d(t)]).T
    return Z[:n], Z[n:]


def method_of_steps(law, A0, A1, B, D, G, w0, tau, t_end, rtol=1e-13, atol=1e-15):
    """x of x' = A0 x + A1 x(t-tau) + B u + D w with u = -K x_tilde - K_w w (closed form),
    zero history, by the method of steps (solve_ivp DOP853, dense output chained).

    Returns a callable t -> x(t) (n, M)."""
    n = A0.shape[0]
    Acl = law.A - B @ law.K
    Fw = D - B @ law.K_w
    pieces = []

    def x_past(t):
        if t <= 0.0:
            return np.zeros(n)
        j = min(int(t / tau + 1e-12), len(pieces) - 1)
        while j > 0 and t < pieces[j][0] - 1e-14:
            j -= 1
        return pieces[j][1](t)[:n]

    y0 = np.concatenate([np.zeros(n), np.zeros(n), w0])
    n_int = int(round(t_end / tau))
    for j in range(n_int):
        t0, t1 = j * tau, (j + 1) * tau

        def rhs(t, y):
            x, xt, w = y[:n], y[n:2 * n], y[2 * n:]
            u = -law.K @ xt - law.K_w @ w
            return np.concatenate([A0 @ x + A1 @ x_past(t - tau) + B @ u + D @ w, Acl @ xt + Fw @ w, G @ w])

        sol = solve_ivp(rhs, (t0, t1), y0, method="DOP853", rtol=rtol, atol=atol, dense_output=True)
        pieces.append((t0, sol.sol))
        y0 = sol.y[:, -1]

    def x_of(t):
        t = np.atleast_1d(t)
        return np.array([x_past(ti) if ti > 0 else np.zeros(n) for ti in t]).T

    return x_of
