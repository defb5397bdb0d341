"""Linear against nonlinear responses: how far the linearisation can be trusted.

``compare`` puts two trajectories of the same closed loop side by side (one on
the linearised plant, one on the nonlinear delayed plant) and reports, per
named signal, the largest and the RMS difference relative to the response
amplitude. ``amplitude_sweep`` repeats that over disturbance amplitudes and
fits the log-log slope: for a smooth plant the difference is second order in
the amplitude (slope 2) until saturation or strongly nonlinear terms
(cross-flow drag, ``|v| v``) take over.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from ._callable_module import make_module_callable
from ._arrays import require_members
from ._casadi_lock import casadi_entry
from ._names import indices_of
from .errors import ArgumentValueError, ShapeError, SimulationError


@dataclass(frozen=True)
class SignalDifference:
    """Difference of one named signal between two responses.

    Attributes
    ----------
    name : str
        Signal name (a state or input name).
    kind : str
        ``"state"`` or ``"input"``.
    amplitude : float
        ``max |reference|`` over time, in the signal's unit.
    max_abs, rms_abs : float
        Largest and root-mean-square absolute difference (signal's unit).
    max_rel, rms_rel : float
        The same divided by ``amplitude``; when the reference never moves
        (amplitude 0) they are 0 for equal signals and inf otherwise.
    """

    name: str
    kind: str
    amplitude: float
    max_abs: float
    rms_abs: float
    max_rel: float
    rms_rel: float

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class Comparison:
    """Per-signal differences between a reference (linear) and a test (nonlinear) response."""

    signals: tuple[SignalDifference, ...]
    t: np.ndarray = field(repr=False)

    def __getitem__(self, name: str) -> SignalDifference:
        for s in self.signals:
            if s.name == name:
                return s
        raise KeyError(name)

    @property
    def worst(self) -> SignalDifference:
        """The signal with the largest relative maximum difference."""
        return max(self.signals, key=lambda s: s.max_rel)

    @property
    def max_rel(self) -> float:
        """Largest relative difference over all signals."""
        return float(self.worst.max_rel)

    def to_dict(self) -> dict[str, Any]:
        return {"signals": [s.to_dict() for s in self.signals], "max_rel": self.max_rel,
                "worst_signal": self.worst.name}

    def table(self) -> str:
        """Markdown table of the differences."""
        lines = ["| signal | amplitude | max diff | RMS diff | max rel | RMS rel |",
                 "| --- | ---: | ---: | ---: | ---: | ---: |"]
        for s in self.signals:
            lines.append(f"| {s.name} | {s.amplitude:.4g} | {s.max_abs:.3g} | {s.rms_abs:.3g} | "
                         f"{s.max_rel:.3g} | {s.rms_rel:.3g} |")
        return "\n".join(lines)


def _deviation(traj, kind: str) -> tuple[np.ndarray, tuple[str, ...]]:
    if kind == "state":
        values = getattr(traj, "x_dev", None)
        values = traj.x if values is None else values
        return np.asarray(values, dtype=float), tuple(traj.state_names)
    values = getattr(traj, "u_dev", None)
    values = traj.u if values is None else values
    return np.asarray(values, dtype=float), tuple(traj.input_names)


def _difference(name, kind, ref, test, t) -> SignalDifference:
    diff = test - ref
    amplitude = float(np.max(np.abs(ref))) if ref.size else 0.0
    max_abs = float(np.max(np.abs(diff))) if diff.size else 0.0
    from scipy.integrate import trapezoid  # here, not at import: scipy.integrate adds ~0.3 s to `import auv_symbolic`

    # RMS over time, with the trapezoidal rule so an uneven grid is weighted right
    span = float(t[-1] - t[0]) if t.size > 1 else 1.0
    rms_abs = float(np.sqrt(trapezoid(diff ** 2, t) / span)) if t.size > 1 else max_abs
    if amplitude > 0.0:
        return SignalDifference(name, kind, amplitude, max_abs, rms_abs, max_abs / amplitude, rms_abs / amplitude)
    # a reference that never moves: equal signals differ by 0, any difference is infinitely relative
    rel = 0.0 if max_abs == 0.0 else float("inf")
    return SignalDifference(name, kind, amplitude, max_abs, rms_abs, rel, 0.0 if rms_abs == 0.0 else float("inf"))


#: what compare() and nonlinear_remainder_by_term read of a trajectory
_TRAJECTORY_MEMBERS = ("t", "x", "u", "x_dev", "u_dev", "state_names", "input_names")


def compare(linear_traj, nonlinear_traj, states: Sequence[str] | None = None,
            inputs: Sequence[str] | None = None) -> Comparison:
    """Differences between the linear and the nonlinear response, per signal.

    Both trajectories are compared in deviation coordinates (``x_dev``,
    ``u_dev``) on the time grid of ``linear_traj``. When the grids differ the
    nonlinear states are taken there from its dense output (the collocation
    polynomials, order s: an interpolation error far below the second-order
    difference being measured, where linear interpolation would add one of first
    order in the amplitude) and its inputs linearly interpolated (they may saturate).
    Runs with commands or a reference compare the same way: ``x_dev`` and
    ``u_dev`` are measured from the trim in both.

    Parameters
    ----------
    linear_traj, nonlinear_traj : Trajectory
        Responses of the same closed loop on the linearised and on the
        nonlinear plant.
    states, inputs : sequence of str, optional
        Signals to compare; by default every state and input of
        ``linear_traj`` (the nonlinear trajectory must have them all).

    Returns
    -------
    Comparison

    Raises
    ------
    NameSelectionError
        When a signal is missing from one of the trajectories.

    Examples
    --------
    >>> cmp = auv.compare(lin_traj, nl_traj)          # doctest: +SKIP
    >>> print(cmp.table())                            # doctest: +SKIP
    """
    for name, traj in (("linear_traj", linear_traj), ("nonlinear_traj", nonlinear_traj)):
        require_members(traj, _TRAJECTORY_MEMBERS, f"compare: {name}", "a Trajectory",
                        "traj = auv.simulate(plant, law, ...), then auv.compare(linear_traj, nonlinear_traj)")
    t = np.asarray(linear_traj.t, dtype=float)
    t_nl = np.asarray(nonlinear_traj.t, dtype=float)
    if t.size == 0 or t_nl.size == 0:
        raise ShapeError("compare() needs two non-empty trajectories")
    same_grid = t.shape == t_nl.shape and np.allclose(t, t_nl, rtol=0.0, atol=1e-12)
    if not same_grid and (t_nl[0] > t[0] + 1e-12 or t_nl[-1] < t[-1] - 1e-12):
        # np.interp would hold the end values and report a difference that was never simulated
        raise ArgumentValueError(f"the nonlinear run covers t = [{t_nl[0]:g}, {t_nl[-1]:g}] s but the linear one "
                         f"[{t[0]:g}, {t[-1]:g}] s: simulate both over the same span")
    signals = []
    dense = not same_grid and callable(getattr(nonlinear_traj, "dense_dev", None)) \
        and getattr(nonlinear_traj, "blocks", None) is not None
    for kind, chosen in (("state", states), ("input", inputs)):
        ref_values, ref_names = _deviation(linear_traj, kind)
        test_values, test_names = _deviation(nonlinear_traj, kind)
        if kind == "state" and dense:
            test_values = nonlinear_traj.dense_dev(t)
        names = ref_names if chosen is None else tuple(chosen)
        ref_idx = indices_of(names, ref_names, kind)
        test_idx = indices_of(names, test_names, f"{kind} (of the nonlinear trajectory)")
        for name, i, j in zip(names, ref_idx, test_idx):
            test_row = test_values[j] if same_grid or (kind == "state" and dense) else np.interp(t, t_nl, test_values[j])
            signals.append(_difference(name, kind, ref_values[i], test_row, t))
    if not signals:
        raise ArgumentValueError("compare(): no signal chosen (states and inputs both empty)")
    return Comparison(tuple(signals), t)


@dataclass(frozen=True)
class AmplitudeSweep:
    """Linear-against-nonlinear difference as a function of disturbance amplitude.

    Attributes
    ----------
    amplitudes : (k,) ndarray
        Scale factors of the disturbance's initial state.
    comparisons : tuple of Comparison
    max_abs : (k,) ndarray
        Largest absolute difference over the chosen signals, per amplitude,
        each signal normalised by its amplitude at the *smallest* scale (so the
        ratio across scales is meaningful).
    slope : float
        Least-squares slope of ``log(max_abs)`` against ``log(amplitude)`` over
        the amplitudes in ``fit_range`` (2 for a smooth plant).
    fit_range : (float, float)
    """

    amplitudes: np.ndarray
    comparisons: tuple[Comparison, ...]
    max_abs: np.ndarray
    slope: float
    fit_range: tuple[float, float]
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"amplitudes": self.amplitudes.tolist(), "max_abs": self.max_abs.tolist(),
                "slope": self.slope, "fit_range": list(self.fit_range),
                "max_rel": [c.max_rel for c in self.comparisons],
                "worst_signal": [c.worst.name for c in self.comparisons], **self.extra}


def loglog_slope(x: Iterable[float], y: Iterable[float]) -> float:
    """Least-squares slope of ``log y`` against ``log x``."""
    x = np.log(np.asarray(list(x), dtype=float))
    y = np.log(np.asarray(list(y), dtype=float))
    return float(np.polyfit(x, y, 1)[0])


def amplitude_sweep(run: Callable[[float], tuple[Any, Any]], amplitudes: Sequence[float],
                    states: Sequence[str] | None = None, fit_range: tuple[float, float] | None = None,
                    progress: bool = False) -> AmplitudeSweep:
    """Compare linear and nonlinear responses over disturbance amplitudes.

    Parameters
    ----------
    run : callable
        ``run(amplitude) -> (linear_traj, nonlinear_traj)``. A
        :class:`SimulationError` (the nonlinear plant diverged) ends the sweep
        there; the amplitude and the message are kept in ``extra["failures"]``.
    amplitudes : sequence of float
        Increasing positive scale factors.
    states : sequence of str, optional
        States to measure (default: all of the linear trajectory's).
    fit_range : (float, float), optional
        Amplitudes between which the slope is fitted (default: all).
    progress : bool
        Show a tqdm bar.
    """
    amplitudes = np.asarray(amplitudes, dtype=float)
    if amplitudes.ndim != 1 or amplitudes.size < 2 or np.any(amplitudes <= 0) or np.any(np.diff(amplitudes) <= 0):
        raise ArgumentValueError(f"amplitude_sweep needs at least two positive, increasing amplitudes, "
                         f"got {amplitudes.tolist()}")
    iterator = amplitudes
    if progress:
        from tqdm.auto import tqdm
        iterator = tqdm(amplitudes, desc="amplitude sweep", unit="run")
    comparisons, raw, failures = [], [], {}
    for a in iterator:
        try:
            lin, nl = run(float(a))
        except SimulationError as exc:
            # where the nonlinear plant diverges is itself the answer; larger amplitudes would too
            failures[float(a)] = " ".join(str(exc).split())  # the whole message, on one line
            break
        cmp = compare(lin, nl, states=states, inputs=[])
        comparisons.append(cmp)
        raw.append([s.max_abs for s in cmp.signals])
    if len(comparisons) < 2:
        raise SimulationError(f"amplitude sweep: fewer than two amplitudes ran ({failures})")
    amplitudes = amplitudes[:len(comparisons)]
    raw = np.asarray(raw)
    # normalise each signal by its linear amplitude at the smallest scale, scaled linearly
    base = np.array([s.amplitude for s in comparisons[0].signals]) / amplitudes[0]
    base[base == 0.0] = np.inf
    max_abs = np.max(raw / base[None, :], axis=1)
    lo, hi = fit_range if fit_range is not None else (amplitudes[0], amplitudes[-1])
    mask = (amplitudes >= lo * (1 - 1e-12)) & (amplitudes <= hi * (1 + 1e-12))
    slope = loglog_slope(amplitudes[mask], max_abs[mask]) if mask.sum() >= 2 else float("nan")
    return AmplitudeSweep(amplitudes, tuple(comparisons), max_abs, slope, (float(lo), float(hi)),
                          {"failures": failures})


@casadi_entry
def nonlinear_remainder_by_term(model, op, traj) -> dict[str, float]:
    """Which model terms make a nonlinear response differ from the linear one.

    For every term group ``F_g`` of ``model.forces`` (rigid body, hydrodynamics,
    cross-flow, restoring, control surfaces, propulsion, current rate) this
    evaluates, along the nonlinear trajectory, the part of the term its
    linearisation at the operating point misses::

        r_g(t) = F_g(x, u, d) - F_g(x*, u*, d*) - J_g [x - x*(t); u - u*; d - d*]

    and returns ``max_t |M^-1 r_g(t)|`` (m/s^2 or rad/s^2, largest over the six
    degrees of freedom). The group with the largest value is what the linear
    model gets most wrong; actuator saturation shows separately, in the inputs.
    Delays are ignored here (every term at ``x(t)``): a diagnostic, not a model.

    Parameters
    ----------
    model : VehicleModel
        Must provide ``forces`` (casadi Function ``(x, u, w) -> groups``) and
        ``mass_matrix()``.
    op : OperatingPoint
    traj : Trajectory
        A nonlinear run (absolute ``x``, ``u``; ``d`` the deviation of the
        disturbance channels from ``op.w``).

    Returns
    -------
    dict
        ``group name -> largest acceleration remainder``.
    """
    import casadi as ca

    require_members(model, ("forces", "mass_matrix"), "nonlinear_remainder_by_term: model", "a VehicleModel",
                    "model = auv.build_model('nps_auv2')")
    require_members(op, ("x", "u", "w", "reference_state"), "nonlinear_remainder_by_term: op", "an OperatingPoint",
                    "op = auv.trim(model, ...)")
    require_members(traj, _TRAJECTORY_MEMBERS, "nonlinear_remainder_by_term: traj", "a Trajectory",
                    "traj = auv.simulate(auv.NonlinearPlant(model, op), law, ...)")
    forces = model.forces
    nx, nu, nw = (forces.size1_in(k) for k in range(3))
    x, u, w = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("w", nw)
    z = ca.vertcat(x, u, w)
    groups = [name for name in forces.name_out() if name not in ("external", "eta_dot")]
    outs = forces(x=x, u=u, w=w)
    remainder = {}
    X = np.asarray(traj.x, dtype=float)
    U = np.asarray(traj.u, dtype=float)
    W = np.asarray(op.w, dtype=float)[:, None] + np.asarray(traj.d, dtype=float)
    Z = np.vstack([X, U, W])
    z_ref = np.vstack([op.reference_state(traj.t), np.repeat(np.asarray(op.u)[:, None], traj.t.size, axis=1),
                       np.repeat(np.asarray(op.w, dtype=float)[:, None], traj.t.size, axis=1)])
    m_inv = np.linalg.inv(model.mass_matrix())
    # the terms along the run in one mapped call; their Jacobians only at the operating point
    values = ca.Function("terms", [z], [outs[name] for name in groups]).map(traj.t.size)(Z)
    at_op = ca.Function("terms_and_jacobians", [z], [v for name in groups
                                                      for v in (outs[name], ca.jacobian(outs[name], z))])(z_ref[:, 0])
    for k, name in enumerate(groups):
        F_now = np.asarray(values[k])
        F_ref, J = np.asarray(at_op[2 * k]), np.asarray(at_op[2 * k + 1])
        # the point moves along the trim trajectory (x_n, y_e grow) but no force depends on that
        r = F_now - F_ref - J @ (Z - z_ref)
        remainder[name] = float(np.max(np.abs(m_inv @ r)))
    return remainder

# `auv_symbolic.compare` is the module and, called, the function (see _callable_module)
make_module_callable(__name__)
