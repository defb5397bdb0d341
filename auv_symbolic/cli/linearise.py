"""``auv-symbolic trim`` and ``auv-symbolic linearise``.

Examples
--------
::

    auv-symbolic trim nps_auv2 --speed 1.5 --json
    auv-symbolic trim remus100 --speed 1.5 --turn-rate 0.05
    auv-symbolic linearise nps_auv2 --speed 1.5 --delay-terms hydrodynamics --tau 0.2 \\
        --states w q z_d theta --inputs delta_s --out out/heave_pitch
"""

from __future__ import annotations

from ..app.arguments import VehicleHelpFormatter, add_case_options, name_list

import json
from pathlib import Path

from ..errors import DelaySpecError

_CONDITION_HELP = ("Trim condition: straight and level by default; --turn-rate gives a steady turn, "
                   "--pitch a steady dive/climb (the two are exclusive).")




def _common(parser) -> None:
    parser.add_argument("vehicle", metavar="VEHICLE",
                        help="vehicle name under models/ (nps_auv2, remus100) or a TOML path")
    add_case_options(parser)
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--turn-rate", type=float, default=None, help="steady turn: yaw rate psi_dot (rad/s)")
    group.add_argument("--pitch", type=float, default=None, help="steady dive: pitch angle theta (rad, < 0 dives)")
    parser.add_argument("--no-delay", action="store_true",
                        help="the undelayed model (A1 = 0), instead of the default delay")


def _model(args):
    from ..app.arguments import vehicle_default
    from ..dynamics.model import StateDelay, build_model

    if args.no_delay:
        if args.tau is not None or args.delay_terms:
            raise DelaySpecError("--no-delay excludes --tau and --delay-terms. Fix: give either --no-delay "
                                 "or the delay you want")
        return build_model(args.vehicle, delay=None)
    terms = name_list(args.delay_terms) or vehicle_default(args, "delay_terms")
    return build_model(args.vehicle, delay=StateDelay(vehicle_default(args, "tau"), tuple(terms)))


def _condition(args):
    from ..app.arguments import vehicle_default
    from ..trim import Dive, SteadyTurn, StraightLevel

    speed, depth = vehicle_default(args, "speed"), vehicle_default(args, "depth")
    if args.turn_rate is not None:
        return SteadyTurn(speed=speed, yaw_rate=args.turn_rate, depth=depth)
    if args.pitch is not None:
        return Dive(speed=speed, pitch=args.pitch, depth=depth)
    return StraightLevel(speed=speed, depth=depth)


def _op_summary(op) -> dict:
    data = op.to_dict()
    data["solver"] = op.info.get("solver")
    data["iterations"] = op.info.get("iterations")
    for key in ("turn_radius", "flight_path_angle"):
        if key in op.info:
            data[key] = op.info[key]
    return data


def run_trim(args) -> int:
    from ..io import to_jsonable
    from ..trim import trim
    model = _model(args)
    op = trim(model, _condition(args))
    if args.json:
        print(json.dumps(to_jsonable(_op_summary(op)), indent=2))
        return 0
    print(f"{model.name}: {op.condition!r}")
    print(f"  {op.status}, residual {op.residual:.3g}")
    print("  states:")
    for name, value, rate in zip(op.state_names, op.x, op.xdot):
        grow = f"   (grows at {rate:.6g}/s)" if name in op.growing_states else ""
        print(f"    {name:>8} = {value: .9g}{grow}")
    print("  inputs:")
    for name, value in zip(op.input_names, op.u):
        print(f"    {name:>8} = {value: .9g}")
    if "turn_radius" in op.info:
        print(f"  turn radius {op.info['turn_radius']:.6g} m")
    return 0


#: the files of ``linearise``'s output set
LINEARISE_FILES = ("linear.npz", "linear.json", "linear.mat", "linear.m", "operating_point.json",
                   "eigenvalues.png", "sparsity_A0.png")


def run_linearise(args) -> int:
    from ..io import atomic_savefig, atomic_write_json, check_output_set, output_set
    from ..linear.files import save_linear_model
    from ..linear.matlab import write_matlab_script
    from ..linear.roots import characteristic_roots
    from ..jacobians import jacobian_sparsity
    from ..linearise import linearise
    from ..plotting.linear import open_loop_eigenvalues, plot_eigenvalues, plot_sparsity
    from ..trim import trim
    check_output_set(args.out, LINEARISE_FILES)
    model = _model(args)
    op = trim(model, _condition(args))
    lin = linearise(model, op, position_frame=args.position_frame)
    structure = jacobian_sparsity(model)["A0"]
    states, inputs = name_list(args.states), name_list(args.inputs)
    disturbances = name_list(args.disturbances)
    if states is not None or inputs is not None or disturbances is not None:
        if states is not None:
            from .._names import indices_of
            keep = indices_of(states, lin.state_names, "state")
            structure = structure[keep][:, keep]
        lin = lin.select(states=states, inputs=inputs, disturbances=disturbances)
    roots = characteristic_roots(lin, count=lin.n_states + 6) if lin.has_delay else None
    figures = {"eigenvalues.png": plot_eigenvalues(lin, roots=roots),
               "sparsity_A0.png": plot_sparsity(lin, "A0", structure=structure)}
    with output_set(args.out, "linearise", LINEARISE_FILES) as out:
        for suffix in (".npz", ".json", ".mat"):
            save_linear_model(lin, out.path(f"linear{suffix}"))
        write_matlab_script(lin, out.path("linear.m"))
        atomic_write_json(out.path("operating_point.json"), _op_summary(op))
        for name, fig in figures.items():
            atomic_savefig(fig, out.path(name))
    written = out.written
    print(f"{model.name}: {op.condition!r}, residual {op.residual:.3g}; "
          f"{lin.n_states} states, {lin.n_inputs} inputs, {lin.n_disturbances} disturbances, tau = {lin.tau:g} s")
    ev = open_loop_eigenvalues(lin)
    if roots is not None:
        print(f"  rightmost characteristic roots of the delayed plant (tau = {lin.tau:g} s): "
              + ", ".join(f"{e:.4g}" for e in roots.roots))
    print(f"  eigenvalues of {'the delay-free limit A0 + A1' if roots is not None else 'A0'}: "
          + ", ".join(f"{e:.4g}" for e in ev))
    for path in written:
        print(f"  wrote {path}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("trim", help="trim a vehicle: straight-level, steady turn or dive",
                              description="Solve for the states and inputs of a steady motion. " + _CONDITION_HELP,
                              formatter_class=VehicleHelpFormatter)
    _common(p)
    p.add_argument("--json", action="store_true", help="print the operating point as JSON")
    p.set_defaults(func=run_trim)

    q = subparsers.add_parser("linearise", help="trim and linearise exactly; write matrices and plots",
                              description="Trim, linearise exactly (A0, A1, B, D, C about the trim trajectory) "
                                          "and write linear.{npz,json,mat}, operating_point.json, "
                                          "linear.m (MATLAB), eigenvalues.png (characteristic roots of the "
                                          "delayed plant) and sparsity_A0.png into --out. " + _CONDITION_HELP,
                              formatter_class=VehicleHelpFormatter)
    _common(q)
    q.add_argument("--states", nargs="+", default=None, metavar="NAME", help="keep only these states (by name)")
    q.add_argument("--inputs", nargs="+", default=None, metavar="NAME", help="keep only these inputs (by name)")
    q.add_argument("--disturbances", nargs="+", default=None, metavar="NAME",
                   help="keep only these disturbance channels (by name)")
    q.add_argument("--position-frame", choices=("ned", "path"), default="ned",
                   help="horizontal position deviation in NED or in the frame turning with the path")
    q.add_argument("--out", required=True, type=Path, help="output directory (created if needed)")
    q.set_defaults(func=run_linearise)
