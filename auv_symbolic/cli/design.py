"""``auv-symbolic design``: the suppression law for a saved linear model or the paper's example.

Reads a model written by ``auv-symbolic linearise --out`` (``linear.json``,
``.npz`` or ``.mat``), optionally selects states, inputs and disturbance
channels by name, designs the law and writes, atomically, ``design.json``
(everything; ``auv_symbolic.law_files.load_law`` reads it back), ``design.npz``
(the matrices with their roles and names), ``design.m`` (MATLAB: the delayed
model as an internal-delay ``ss`` and the law's matrices) and ``roots.png``.

Examples
--------
``auv-symbolic design --paper --out out/paper``
``auv-symbolic design lin.json --states w q z_d theta --inputs delta_s --q 25,100,4,100 --r 8``
"""

from __future__ import annotations

import numpy as np

from ..errors import ArgumentValueError, DelaySpecError, ModelFileError, ShapeError
from ..app.arguments import VehicleHelpFormatter, name_list


_DESCRIPTION = (
    "Design the optimal disturbance-suppression law (Riccati and Sylvester equations on the delay-free "
    "model A = A0 + expm(-tau A) A1) for a linear model written by `auv-symbolic linearise --out` or for "
    "the paper's example, and write design.json, design.npz, design.m (MATLAB) and roots.png into --out. "
    "Waves are built at the model's own operating point (its speed, depth and heading) for its vehicle.")


def register(subparsers) -> None:
    p = subparsers.add_parser("design", help="design the optimal disturbance-suppression law",
                              description=_DESCRIPTION, formatter_class=VehicleHelpFormatter)
    p.add_argument("model", nargs="?", metavar="MODEL_FILE",
                   help="linear model file (.json, .npz or .mat written by `linearise --out`)")
    p.add_argument("--paper", action="store_true", help="use the example of Liu et al. (2022), Section V")
    p.add_argument("--states", nargs="+", metavar="NAME", help="state names to keep (space or comma separated)")
    p.add_argument("--inputs", nargs="+", metavar="NAME", help="input names to keep")
    p.add_argument("--disturbances", nargs="+", metavar="NAME",
                   help="disturbance channel names to keep (with --exosystem waves: a subset of X_ext ... N_ext)")
    p.add_argument("--q", default="1", help="state weight Q: a scalar (times I) or n comma-separated diagonal "
                                            "entries, one per state, e.g. --q 25,100,4,100")
    p.add_argument("--r", default="1", help="input weight R: a scalar (times I) or p comma-separated diagonal entries")
    p.add_argument("--tau", type=float, help="state delay (s), > 0; default: the model file's own")
    p.add_argument("--exosystem", choices=("paper", "waves", "none"), default=None,
                   help="disturbance model: the paper's G (default with --paper), JONSWAP waves onto "
                        "X_ext ... N_ext (default for a vehicle model), or none")
    p.add_argument("--channels", nargs="+", metavar="NAME",
                   help="plant disturbance channels the 'paper' exosystem drives (default: the first two)")
    p.add_argument("--hs", type=float, default=None, help="waves: significant height (m); default per vehicle")
    p.add_argument("--tp", type=float, default=None, help="waves: peak period (s); default per vehicle")
    p.add_argument("--components", type=int, default=None,
                   help="waves: number of harmonics (default: 6, as the demo)")
    p.add_argument("--seed", type=int, default=None, help="waves: random seed of the phases (default: 7, as the demo)")
    p.add_argument("--speed", type=float, default=None,
                   help="waves: forward speed for the encounter frequency (m/s); default: the model file's trim speed")
    p.add_argument("--depth", type=float, default=None,
                   help="waves: depth of the vehicle (m); default: the model file's trim depth")
    p.add_argument("--heading", type=float, default=None,
                   help="waves: vehicle heading (rad); default: the model file's trim heading")
    p.add_argument("--roots", type=int, default=None,
                   help="open-loop characteristic roots to compute (default: 2 n + 6)")
    p.add_argument("--out", default="auv_symbolic_out/design", help="output directory")
    p.set_defaults(func=run)


def _weight(text: str, size: int, name: str) -> np.ndarray:
    try:
        vals = [float(s) for s in str(text).replace(" ", "").split(",") if s]
    except ValueError:
        raise ArgumentValueError(f"--{name} must be a number or comma-separated numbers, got {text!r}") from None
    if len(vals) == 1:
        return vals[0] * np.eye(size)
    if len(vals) != size:
        raise ShapeError(f"--{name} has {len(vals)} entries; give 1 or {size} (one per "
                         f"{'state' if name == 'q' else 'input'})")
    return np.diag(vals)


def _waves(args, lin):
    """The JONSWAP exosystem at the model's operating point (speed, depth, heading) for its vehicle's body,
    as the demo builds it; a value given on the command line wins."""
    from ..app.case import CaseConfig, wave_body
    from ..disturbance import Jonswap, wave_exosystem
    from ..vehicle import load_vehicle

    condition = getattr(lin.operating_point, "condition", None)
    point = {k: getattr(condition, k, None) for k in ("speed", "depth", "heading")}
    point["heading"] = point["heading"] if point["heading"] is not None else 0.0  # waves from ahead-relative 0
    given = {k: getattr(args, k) for k in point}
    missing = [k for k in point if given[k] is None and point[k] is None]
    if missing:
        raise ModelFileError(f"the model holds no operating point with {', '.join(missing)} for its waves; "
                             f"Fix: give {' '.join('--' + k for k in missing)} (speed through the water in m/s, depth in m), "
                             "or design on a model written by `auv-symbolic linearise --out`")
    speed, depth, heading = (given[k] if given[k] is not None else float(point[k]) for k in point)
    vehicle = lin.info.get("vehicle")
    case = CaseConfig.for_vehicle(vehicle or "nps_auv2")
    body = {"body": wave_body(load_vehicle(vehicle))} if vehicle else {}
    return wave_exosystem(Jonswap(hs=args.hs if args.hs is not None else case.hs,
                                  tp=args.tp if args.tp is not None else case.tp),
                          n_components=args.components if args.components is not None else case.n_components,
                          seed=args.seed if args.seed is not None else case.seed,
                          heading=heading, depth=depth, speed=speed, **body)


def build(args):
    """Model, weights and exosystem from the parsed arguments (no files written)."""
    from ..disturbance import Exosystem
    from ..examples import liu2022

    if args.paper and args.model:
        raise ModelFileError("give either a model file or --paper, not both")
    if args.paper:
        lin = liu2022.model()
    elif args.model:
        from ..linear.files import load_linear_model

        lin = load_linear_model(args.model)
    else:
        raise ModelFileError("no model: give a linear model file (from `linearise --out`) or --paper")
    states, inputs, dist = name_list(args.states), name_list(args.inputs), name_list(args.disturbances)
    if states or inputs or dist:
        lin = lin.select(states=states, inputs=inputs, disturbances=dist)
    if args.tau is not None:
        from .._arrays import delay_seconds
        lin = lin.with_matrices(tau=delay_seconds(args.tau, "--tau", positive=True, error=DelaySpecError))
    Q = _weight(args.q, lin.n_states, "q")
    R = _weight(args.r, lin.n_inputs, "r")
    kind = args.exosystem or ("paper" if args.paper else "waves")
    if kind == "paper":
        channels = name_list(args.channels) or list(lin.disturbance_names[:2])
        if len(channels) != 2:
            raise ShapeError(f"the paper's exosystem drives 2 channels; the model has {lin.disturbance_names}")
        exo = Exosystem(G=liu2022.G, disturbance_names=channels, state_names=("w1", "w2"), w0=np.ones(2))
    elif kind == "waves":
        exo = _waves(args, lin)
    else:
        exo = None
    return lin, Q, R, exo


#: the files of ``design``'s output set
DESIGN_FILES = ("design.json", "design.npz", "design.m", "roots.png")


def run(args) -> int:
    from .. import io
    from ..linear.delay_free import delay_free
    from ..gains import design_law
    from ..law_files import save_law, save_law_arrays, write_law_matlab_script
    from ..plotting.spectra import plot_law_spectrum

    io.check_output_set(args.out, DESIGN_FILES)  # a bad --out fails before the work, creating nothing
    lin, Q, R, exo = build(args)
    dfree = delay_free(lin)
    count = args.roots if args.roots is not None else 2 * lin.n_states + 6
    law = design_law(dfree, Q=Q, R=R, exosystem=exo, root_count=count)
    fig = plot_law_spectrum(law)
    with io.output_set(args.out, "design", DESIGN_FILES) as files:
        save_law(law, files.path("design.json"))  # law.to_dict(), the model included: load_law reads it back
        save_law_arrays(law, files.path("design.npz"))
        write_law_matlab_script(law, files.path("design.m"))
        io.atomic_savefig(fig, files.path("roots.png"))
    out = files.target
    print(f"delay-free A: Newton {dfree.iterations} iterations ({dfree.method}), relative residual "
          f"{dfree.residual:.2e}")
    print(f"CARE residual {law.care_residual:.2e}, Sylvester residual {law.sylvester_residual:.2e}")
    print(f"K =\n{np.array2string(law.K, precision=5)}\nK_w =\n{np.array2string(law.K_w, precision=5)}")
    print("closed-loop eigenvalues:", np.array2string(law.closed_loop_eigenvalues, precision=4))
    r = law.open_loop_roots
    print("rightmost uncontrolled roots:", np.array2string(law.uncontrolled_roots[:4], precision=4),
          f"({len(r)} of {r.requested} requested roots found; every root with Re s > "
          f"{r.certified_real_part:.4g} is listed)")
    print(f"wrote {out / 'design.json'}, {out / 'design.npz'}, {out / 'design.m'}, {out / 'roots.png'}")
    return 0
