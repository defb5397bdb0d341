"""Exact frequency responses of the delayed plant, open and closed loop (no Pade)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from .._arrays import FrozenArrays, delay_seconds, readonly
from .._names import indices_of
from ..errors import ArgumentValueError
from .loop import (FEEDFORWARD_MODES, check_model, check_omega, check_pade_order, feedforward_matrix, plant_delta,
                   solve, wire_law)


@dataclass(frozen=True, eq=False)
class FrequencyResponse(FrozenArrays):
    """A frequency response ``H(j omega)`` with the names of its axes.

    Attributes
    ----------
    omega : (F,) ndarray
        Frequencies (rad/s), > 0.
    H : (q, r, F) complex ndarray
        Response of output ``i`` to input ``j`` at ``omega[k]`` (output units
        per input unit).
    output_names, input_names : tuple of str
    closed_loop : bool
    feedforward : str
        ``"none"``, ``"measured"`` or ``"ideal"`` (closed loop; see
        :func:`frequency_response`), ``""`` for the open loop.
    plant_tau : float
        The plant's delay used (s).
    law_tau : float or None
        The law's memory window (s); None for the open loop.
    pade_order : int or None
        None: exact. An integer: the plant's ``e^{-s tau}`` replaced by its
        Pade approximant of that order (for comparison).
    info : mapping

    Examples
    --------
    >>> import numpy as np
    >>> import auv_symbolic as auv
    >>> from auv_symbolic.analysis import frequency_response
    >>> lin = auv.LinearDelayModel(A0=[[-1.0]], A1=[[0.5]], B=[[1.0]], tau=0.1)
    >>> fr = frequency_response(lin, [1.0])
    >>> bool(np.isclose(fr.H[0, 0, 0], 1 / (1j + 1.0 - 0.5 * np.exp(-0.1j))))
    True
    """

    omega: np.ndarray
    H: np.ndarray
    output_names: tuple[str, ...]
    input_names: tuple[str, ...]
    closed_loop: bool = False
    feedforward: str = ""
    plant_tau: float = 0.0
    law_tau: float | None = None
    pade_order: int | None = None
    info: Mapping[str, Any] = field(default_factory=dict)

    def response(self, output: str, input: str) -> np.ndarray:
        """``H`` of one output and one input, by name: (F,) complex."""
        i = indices_of([output], self.output_names, "output")[0]
        j = indices_of([input], self.input_names, "input")[0]
        return self.H[i, j]

    def magnitude(self) -> np.ndarray:
        """``|H|`` (output units per input unit), shape (q, r, F)."""
        return np.abs(self.H)

    def magnitude_db(self) -> np.ndarray:
        """``20 log10 |H|`` (dB), shape (q, r, F)."""
        with np.errstate(divide="ignore"):
            return 20.0 * np.log10(np.abs(self.H))

    def phase(self, unwrap: bool = True) -> np.ndarray:
        """Phase (deg), unwrapped along frequency unless ``unwrap=False``; shape (q, r, F)."""
        ph = np.angle(self.H)
        if unwrap:
            ph = np.unwrap(ph, axis=-1)
        return np.degrees(ph)

    def singular_values(self) -> np.ndarray:
        """Singular values of ``H(j omega)`` at every frequency, descending: (min(q, r), F)."""
        return np.linalg.svd(np.moveaxis(self.H, -1, 0), compute_uv=False).T

    def select(self, outputs: Sequence[str] | None = None, inputs: Sequence[str] | None = None
               ) -> "FrequencyResponse":
        """A response with fewer outputs and inputs, by name."""
        oi = list(range(len(self.output_names))) if outputs is None else indices_of(outputs, self.output_names,
                                                                                      "output")
        ii = list(range(len(self.input_names))) if inputs is None else indices_of(inputs, self.input_names, "input")
        return FrequencyResponse(self.omega, readonly(self.H[np.ix_(oi, ii)], complex),
                                 tuple(self.output_names[k] for k in oi), tuple(self.input_names[k] for k in ii),
                                 self.closed_loop, self.feedforward, self.plant_tau, self.law_tau, self.pade_order,
                                 dict(self.info))

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dictionary: ``H`` as nested lists of ``[re, im]`` pairs (JSON-ready)."""
        return {"omega": self.omega.tolist(), "H_real": self.H.real.tolist(), "H_imag": self.H.imag.tolist(),
                "output_names": list(self.output_names), "input_names": list(self.input_names),
                "closed_loop": self.closed_loop, "feedforward": self.feedforward, "plant_tau": self.plant_tau,
                "law_tau": self.law_tau, "pade_order": self.pade_order, "info": dict(self.info),
                "axes": "H[output, input, frequency]; omega in rad/s"}

    def __repr__(self) -> str:
        kind = f"closed loop, feedforward={self.feedforward!r}" if self.closed_loop else "open loop"
        return (f"FrequencyResponse({len(self.output_names)} outputs x {len(self.input_names)} inputs x "
                f"{self.omega.size} frequencies, {kind})")


def frequency_response(model, omega, *, law=None, inputs: Sequence[str] | None = None,
                       outputs: Sequence[str] | None = None, feedforward: str = "none",
                       pade_order: int | None = None, plant_tau: float | None = None) -> FrequencyResponse:
    """Exact frequency response of the delayed model, open loop or closed by the law.

    Open loop (``law=None``)::

        H(s) = C (s I - A0 - A1 e^{-s tau})^{-1} [B  D],     s = j omega,

    inputs the actuators then the disturbance channels (``inputs`` picks
    them by name), outputs ``model.output_names``.

    Closed loop (``law=``): the law acts by name on its own states and inputs
    of ``model`` (a heave-pitch law on the 12-state linearisation: the other
    inputs stay at trim), ``u_l = -K x~ + u_ff`` with the exact transform of
    its memory term (eq. 19),

        x~(s) = T(s) E x(s),  T(s) = I + (s I - A)^{-1} (expm(-A tau_l) - e^{-s tau_l} I) A1_l,

    an entire function of ``s`` (the singularity at ``eig(A)`` is removable;
    it is evaluated in the eigenbasis without cancellation, see
    :mod:`auv_symbolic.analysis.memory`). With
    ``Delta_cl(s) = s I - A0 - A1 e^{-s tau_p} + B_l K T(s) E``::

        x = Delta_cl^{-1} (B v + (D + B_l Phi(s)) d),   y = C x,   u_l = -K T(s) E x + Phi(s) d,

    where ``v`` is an additive disturbance at the plant input of each
    actuator (the closed loop's inputs have the open loop's names and
    order: actuators, then disturbance channels), and the outputs are the
    model's outputs followed by the law's commands ``u_l`` (named by their
    inputs). ``Phi`` is the feedforward, see ``feedforward``.

    Parameters
    ----------
    model : LinearDelayModel
        The plant (deviation coordinates).
    omega : (F,) array_like
        Frequencies (rad/s), finite and > 0.
    law : SuppressionLaw, optional
        Closes the loop.
    inputs, outputs : sequence of str, optional
        Names to keep (all by default).
    feedforward : {"none", "measured", "ideal"}
        What the law's ``-K_w w`` does for an external disturbance ``d``.
        ``"none"`` (default): nothing. ``w`` is the exosystem's state; a
        response from ``d`` treats ``d`` as an external signal, which does
        not tell the law ``w``: this is the feedback-only loop, the honest
        answer for a disturbance the law does not measure. ``"measured"``:
        ``w = H^-1 d`` where the exosystem's ``H`` is square and invertible
        (the paper's example, ``H = I``), a static feedforward of the
        measured disturbance; any other ``H`` raises. ``"ideal"``: the
        feedforward the design (eq. 25) gives a harmonic of each frequency,
        ``R^-1 B^T ((A - B K)^T + s I)^-1 P D`` (anticausal; the limit of an
        exosystem that holds that harmonic, see
        :func:`auv_symbolic.analysis.loop.feedforward_matrix`).
    pade_order : int, optional
        Replace the plant's ``e^{-s tau_p}`` by its Pade approximant of this
        order, to see what the approximation costs; the law's memory term
        stays exact (a Pade approximant there would put poles at ``eig(A)``).
    plant_tau : float, optional
        The plant's delay (s); ``model.tau`` by default.

    Returns
    -------
    FrequencyResponse

    Raises
    ------
    ArgumentValueError
        Frequencies not finite or not > 0; a feedforward that this law cannot have.
    ArgumentTypeError
        ``model`` is not a LinearDelayModel, or ``law`` not a designed law.
    NameSelectionError
        An unknown input or output name, or a law whose states or inputs the model does not have.

    Examples
    --------
    >>> import numpy as np
    >>> from auv_symbolic.analysis import frequency_response
    >>> from auv_symbolic.examples import liu2022
    >>> fr = frequency_response(liu2022.model(), np.logspace(-1, 2, 200), law=liu2022.design())
    >>> fr.H.shape, fr.output_names
    ((2, 3, 200), ('y', 'u'))
    """
    model = check_model(model, "frequency_response")
    w = check_omega(omega)
    pade_order = check_pade_order(pade_order)
    tau_p = model.tau if plant_tau is None else delay_seconds(plant_tau, "plant_tau")
    s = 1j * w
    all_inputs = tuple(model.input_names) + tuple(model.disturbance_names)
    ii = list(range(len(all_inputs))) if inputs is None else indices_of(inputs, all_inputs, "input")
    input_names = tuple(all_inputs[k] for k in ii)
    p = model.n_inputs
    if law is None:
        if feedforward != "none":
            raise ArgumentValueError(f"feedforward={feedforward!r} needs a law; the open loop has none")
        rhs = np.hstack([model.B, model.D])[:, ii]
        X = solve(plant_delta(model, s, tau_p, pade_order), rhs)
        out_names = tuple(model.output_names)
        Y = model.C @ X
        law_tau = None
    else:
        if feedforward not in FEEDFORWARD_MODES:
            raise ArgumentValueError(f"feedforward must be one of {FEEDFORWARD_MODES}, got {feedforward!r}")
        wiring = wire_law(model, law, "frequency_response")
        Fb = wiring.feedback(s)
        delta = plant_delta(model, s, tau_p, pade_order) + wiring.B_l @ Fb
        rhs = np.broadcast_to(np.hstack([model.B, model.D]), (w.size, model.n_states, p + model.n_disturbances)).copy()
        direct = np.zeros((w.size, wiring.K.shape[0], p + model.n_disturbances), dtype=complex)
        Phi = feedforward_matrix(wiring, s, feedforward, model.disturbance_names)
        if Phi is not None:
            rhs = rhs.astype(complex)
            rhs[:, :, p:] += wiring.B_l @ Phi
            direct[:, :, p:] = Phi
        rhs = rhs[:, :, ii]
        X = solve(delta, rhs)
        Y = np.concatenate([model.C @ X, -Fb @ X + direct[:, :, ii]], axis=1)
        out_names = tuple(model.output_names) + tuple(wiring.command_names)
        law_tau = wiring.tau_law
    oi = list(range(len(out_names))) if outputs is None else indices_of(outputs, out_names, "output")
    H = np.moveaxis(Y[:, oi, :], 0, -1)
    return FrequencyResponse(readonly(w), readonly(H, complex), tuple(out_names[k] for k in oi), input_names,
                             law is not None, feedforward if law is not None else "", float(tau_p), law_tau,
                             pade_order, {})

