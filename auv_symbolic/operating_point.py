"""The operating point (trim trajectory) a linearisation is taken about."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ._arrays import FrozenArrays, as_vector


@dataclass(frozen=True, eq=False)
class OperatingPoint(FrozenArrays):
    """A trim trajectory ``x*(t) = x + xdot * t`` with constant ``u`` and ``w``.

    At trim every velocity and attitude is constant; only the states that grow
    along the path (``x_n``, ``y_e``, ``z_d`` in a dive, ``psi`` in a turn) have
    a nonzero ``xdot``. Deviation coordinates are ``x(t) - x*(t)``.

    Attributes
    ----------
    x : (12,) ndarray
        State at t = 0 (SI units, radians), in the model's state order.
    u : ndarray
        Trim inputs (rad, rpm).
    w : ndarray
        Disturbance held constant (N, N m, m/s).
    xdot : (12,) ndarray
        Model right-hand side at the point; zero except for the growing states.
    condition : object
        The trim condition that produced it.
    residual : float
        Largest absolute residual of the trim equations.
    status : str
        Solver status.
    model_id : str
        Identifier of the model it belongs to (checked by ``linearise``).
    state_names, input_names, disturbance_names : tuple of str
    growing_states : tuple of str
        States excluded from the trim equations because they grow along the path.
    info : mapping
        Solver statistics and anything else worth keeping.
    """

    x: np.ndarray
    u: np.ndarray
    w: np.ndarray
    xdot: np.ndarray
    condition: Any = None
    residual: float = float("nan")
    status: str = ""
    model_id: str = ""
    state_names: tuple[str, ...] = ()
    input_names: tuple[str, ...] = ()
    disturbance_names: tuple[str, ...] = ()
    growing_states: tuple[str, ...] = ()
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "x", as_vector(self.x, "operating point x"))
        object.__setattr__(self, "u", as_vector(self.u, "operating point u"))
        object.__setattr__(self, "w", as_vector(self.w, "operating point w"))
        object.__setattr__(self, "xdot", as_vector(self.xdot, "operating point xdot", self.x.size))
        for name in ("state_names", "input_names", "disturbance_names", "growing_states"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        object.__setattr__(self, "info", dict(self.info))


    def reference_state(self, t) -> np.ndarray:
        """The trim trajectory ``x*(t)``: (12,) for a scalar t, (12, len(t)) for an array.

        ``x + xdot t`` for every state, except ``x_n`` and ``y_e`` in a turn
        (``psi`` growing), which follow the circle: the horizontal velocity
        rotates with the heading, ``p(t) = p0 + (1/psi_dot)
        [[sin a, cos a - 1], [1 - cos a, sin a]] v_h0`` with ``a = psi_dot t``.
        """
        t = np.asarray(t, dtype=float)
        out = self.x + self.xdot * t if t.ndim == 0 else self.x[:, None] + self.xdot[:, None] * t[None, :]
        names = self.state_names
        if not names or "psi" not in names or self.xdot[names.index("psi")] == 0.0:
            return out
        ix, iy, ipsi = names.index("x_n"), names.index("y_e"), names.index("psi")
        rate, vx, vy = self.xdot[ipsi], self.xdot[ix], self.xdot[iy]
        a = rate * t
        out[ix] = self.x[ix] + (np.sin(a) * vx + (np.cos(a) - 1.0) * vy) / rate
        out[iy] = self.x[iy] + ((1.0 - np.cos(a)) * vx + np.sin(a) * vy) / rate
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dictionary for JSON output."""
        cond = self.condition
        if hasattr(cond, "__dataclass_fields__"):
            from dataclasses import asdict
            cond = {"type": type(cond).__name__, **asdict(cond)}
        return {
            "x": dict(zip(self.state_names, self.x.tolist())) if self.state_names else self.x.tolist(),
            "u": dict(zip(self.input_names, self.u.tolist())) if self.input_names else self.u.tolist(),
            "w": dict(zip(self.disturbance_names, self.w.tolist())) if self.disturbance_names else self.w.tolist(),
            "xdot": dict(zip(self.state_names, self.xdot.tolist())) if self.state_names else self.xdot.tolist(),
            "condition": cond, "residual": self.residual, "status": self.status,
            "model_id": self.model_id, "growing_states": list(self.growing_states),
        }
