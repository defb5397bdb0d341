"""Axis labels of named signals: a math symbol, the unit, and the factor the
plot applies (angles and fin deflections are drawn in degrees, the package
computes in radians).

Names the vehicle models use (states, inputs, disturbance channels) have their
symbol and unit; a name such as ``x1`` or ``w2``, or a single letter (the
paper's example, which is dimensionless) becomes ``$x_{1}$``, ``$u$`` with no
unit; any other name is drawn as it is.

Examples
--------
>>> signal_label("theta", deviation=True)
('$\\\\Delta \\\\theta$ (deg)', 57.29577951308232)
>>> signal_label("x1")
('$x_{1}$', 1.0)
"""

from __future__ import annotations

import math
import re

__all__ = ["SIGNALS", "STATES", "INPUTS", "DISTURBANCES", "signal_label"]

_DEG = 180.0 / math.pi

#: state (and output) name -> (math symbol, unit, factor from the package's unit to the plotted one)
STATES: dict[str, tuple[str, str, float]] = {
    "x_n": ("x_n", "m", 1.0), "y_e": ("y_e", "m", 1.0), "z_d": ("z_d", "m", 1.0),
    "phi": (r"\phi", "deg", _DEG), "theta": (r"\theta", "deg", _DEG), "psi": (r"\psi", "deg", _DEG),
    "u": ("u", "m/s", 1.0), "v": ("v", "m/s", 1.0), "w": ("w", "m/s", 1.0),
    "p": ("p", "deg/s", _DEG), "q": ("q", "deg/s", _DEG), "r": ("r", "deg/s", _DEG),
}
#: input name -> (symbol, unit, factor): fins in deg, the shaft in rpm
INPUTS: dict[str, tuple[str, str, float]] = {
    "delta_r": (r"\delta_r", "deg", _DEG), "delta_s": (r"\delta_s", "deg", _DEG),
    "delta_bp": (r"\delta_{bp}", "deg", _DEG), "delta_bs": (r"\delta_{bs}", "deg", _DEG),
    "n_rpm": ("n", "rpm", 1.0),
}
#: disturbance channel name -> (symbol, unit, factor)
DISTURBANCES: dict[str, tuple[str, str, float]] = {
    "X_ext": (r"X_\mathrm{ext}", "N", 1.0), "Y_ext": (r"Y_\mathrm{ext}", "N", 1.0),
    "Z_ext": (r"Z_\mathrm{ext}", "N", 1.0), "K_ext": (r"K_\mathrm{ext}", "N m", 1.0),
    "M_ext": (r"M_\mathrm{ext}", "N m", 1.0), "N_ext": (r"N_\mathrm{ext}", "N m", 1.0),
    "current_n": (r"v_{c,n}", "m/s", 1.0), "current_e": (r"v_{c,e}", "m/s", 1.0),
    "current_d": (r"v_{c,d}", "m/s", 1.0), "wave_elevation": (r"\zeta", "m", 1.0),
}
#: every table, by the kind of signal it names
SIGNALS = {"state": STATES, "output": STATES, "input": INPUTS, "disturbance": DISTURBANCES}

_INDEXED = re.compile(r"^([A-Za-z])(\d+)$")


def signal_label(name: str, kind: str | None = None, *, deviation: bool = False,
                 tilde: bool = False) -> tuple[str, float]:
    """Axis label of the signal ``name`` and the factor to multiply its values by.

    Parameters
    ----------
    name : str
        A state, input, output or disturbance name.
    kind : {"state", "output", "input", "disturbance"}, optional
        Which table to read (the paper's input ``u`` is no surge speed); all when omitted.
    deviation : bool
        Prefix the symbol with Delta (a deviation from the trim).
    tilde : bool
        Put a tilde on the symbol (the transformed state of the law).

    Returns
    -------
    label : str
        Matplotlib mathtext with the unit in brackets, e.g. ``"$\\Delta\\delta_s$ (deg)"``.
    factor : float
        ``180 / pi`` for angles and angular rates (drawn in deg, deg/s), else 1.
    """
    tables = [SIGNALS[kind]] if kind in SIGNALS else [STATES, INPUTS, DISTURBANCES]
    symbol, unit, factor = next((t[name] for t in tables if name in t), (None, "", 1.0))
    if symbol is None:
        match = _INDEXED.match(name)
        if match is None and not (len(name) == 1 and name.isalpha()):
            return (f"Δ{name}" if deviation else name), 1.0
        symbol = name if match is None else f"{match.group(1)}_{{{match.group(2)}}}"
    if tilde:  # on the base symbol: x_{1} -> \tilde{x}_{1}
        base, sep, sub = symbol.partition("_")
        symbol = rf"\tilde{{{base}}}" + sep + sub
    text = f"$\\Delta {symbol}$" if deviation else f"${symbol}$"
    return (f"{text} ({unit})" if unit else text), factor
