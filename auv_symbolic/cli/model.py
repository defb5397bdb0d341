"""``auv-symbolic model VEHICLE``: build the model and print a readable summary.

States, inputs, disturbances, delay terms, the mass matrix and the right-hand
side at straight-and-level flight (shaft speed from a 1-D solve for u_dot = 0;
the full trim solver is ``auv_symbolic.trim``).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from ..app.arguments import VehicleHelpFormatter, add_case_options, name_list, vehicle_default
from ..errors import DelaySpecError, ModelFileError, TrimError


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "model", help="build a vehicle model and print a summary",
        description="Build the symbolic 6-DOF model of VEHICLE (a name under models/ or a .toml path) with "
                    "its state delay and print states, inputs, disturbances, delay terms, the mass matrix and "
                    "the right-hand side at straight-and-level flight.",
        formatter_class=VehicleHelpFormatter)
    parser.add_argument("vehicle", nargs="?", default="nps_auv2", metavar="VEHICLE",
                        help="vehicle name under models/ (nps_auv2, remus100) or a .toml path")
    add_case_options(parser, depth=False)
    parser.add_argument("--no-delay", action="store_true",
                        help="the undelayed model (x_tau has no effect), instead of the default delay")
    parser.add_argument("--set", dest="changes", action="append", default=[], metavar="KEY=VALUE",
                        help="change a parameter, e.g. --set rho=1025 (repeatable)")
    parser.set_defaults(func=run)


def _parse_changes(items: list[str], vehicle) -> dict:
    """``--set KEY=VALUE`` items as typed values: the vehicle's schema gives each key's kind."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ModelFileError(f"--set {item!r}: expected KEY=VALUE. Fix: e.g. --set rho=1025.")
        try:
            out[key.strip()] = vehicle.parse_parameter(key.strip(), value)
        except ModelFileError as exc:
            raise ModelFileError(f"--set {item!r}: {exc}") from None
    return out


def straight_level_rpm(model, speed: float) -> float:
    """Shaft speed (rpm) giving u_dot = 0 at straight-and-level flight, fins at zero.

    A bracketing 1-D solve on u_dot(n) over (0, shaft limit].
    """
    from scipy.optimize import brentq

    x = np.zeros(model.n_states)
    x[model.state_names.index("u")] = speed
    k_rpm = model.input_names.index("n_rpm")
    k_u = model.state_names.index("u")

    def surge(n: float) -> float:
        u = np.zeros(model.n_inputs)
        u[k_rpm] = n
        return float(model.xdot(x, u)[k_u])

    hi = float(model.input_upper[k_rpm])
    lo = 1e-3
    if surge(lo) * surge(hi) > 0:
        raise TrimError(f"no shaft speed in (0, {hi:g}] rpm gives u_dot = 0 at {speed} m/s for "
                        f"{model.name!r}. Fix: choose a lower --speed.")
    return brentq(surge, lo, hi, xtol=1e-12, rtol=1e-14, maxiter=200)


def _matrix(mat: np.ndarray, labels) -> str:
    head = "        " + "".join(f"{lab:>12}" for lab in labels)
    rows = [head] + [f"{lab:>8}" + "".join(f"{v:12.5g}" for v in row) for lab, row in zip(labels, mat)]
    return "\n".join(rows)


def run(args: argparse.Namespace) -> int:
    from ..dynamics.model import DELAY_TERMS, StateDelay, build_model
    from ..vehicle import load_vehicle

    vehicle = load_vehicle(args.vehicle)
    changes = _parse_changes(args.changes, vehicle)
    if changes:
        vehicle = vehicle.with_parameters(**changes)
    delay = None
    if args.no_delay:
        if args.tau is not None or args.delay_terms:
            raise DelaySpecError("--no-delay excludes --tau and --delay-terms. Fix: give either --no-delay "
                                 "or the delay you want")
    else:
        terms = name_list(args.delay_terms) or vehicle_default(args, "delay_terms")
        delay = StateDelay(vehicle_default(args, "tau"), tuple(terms))
    model = build_model(vehicle, delay=delay)
    speed = vehicle_default(args, "speed")
    if not (math.isfinite(speed) and speed > 0):
        raise TrimError(f"--speed must be positive and finite, got {speed!r}. Fix: e.g. --speed 1.5.")
    n_trim = straight_level_rpm(model, speed)
    x = np.zeros(model.n_states)
    x[model.state_names.index("u")] = speed
    u = np.zeros(model.n_inputs)
    u[model.input_names.index("n_rpm")] = n_trim
    xdot = model.xdot(x, u)

    lines = [f"vehicle      {model.name}  ({vehicle.path})",
             f"description  {vehicle.data['description']}",
             f"model_id     {model.model_id}",
             f"build time   {model.build_seconds * 1e3:.1f} ms",
             f"mass         {vehicle.derived['mass']:.6g} kg, W = {vehicle.derived['W']:.6g} N, "
             f"B = {vehicle.derived['B']:.6g} N, rho = {vehicle.derived['rho']:g} kg/m^3, g = {vehicle.derived['g']:g}",
             f"forms        hydrodynamics={vehicle.section('hydrodynamics')['form']}, "
             f"crossflow={vehicle.section('crossflow')['form']}, propulsion={vehicle.section('propulsion')['form']}, "
             f"control_surfaces={vehicle.section('control_surfaces')['form']}",
             "",
             f"states ({model.n_states})       " + ", ".join(model.state_names),
             f"inputs ({model.n_inputs})        " + ", ".join(
                 f"{n} [{lo:g}, {hi:g}]" for n, lo, hi in zip(model.input_names, model.input_lower, model.input_upper)),
             "                  (fins in rad, shaft in rpm; limits are not applied inside the model)",
             f"disturbances ({model.n_disturbances})  " + ", ".join(model.disturbance_names),
             ""]
    if delay is None:
        lines.append(f"delay        none (x_tau has no effect); available terms: {', '.join(DELAY_TERMS)}")
    else:
        lines.append(f"delay        tau = {delay.tau:g} s on: {', '.join(delay.terms) or '(no terms)'}")
        for term in delay.terms:
            lines.append(f"             {term}: {model.info['term_doc'][term]}")
    lines += ["", "mass matrix M = M_RB + M_A:", _matrix(model.mass_matrix(), model.state_names[6:]), "",
              f"straight-and-level flight at u = {speed:g} m/s, fins 0, n = {n_trim:.6f} rpm (u_dot = 0):",
              "  " + "  ".join(f"{n}={v:.4g}" for n, v in zip(model.state_names, xdot))]
    print("\n".join(lines))
    return 0
