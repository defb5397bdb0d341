"""``auv-symbolic design``: the suppression law for a saved linear model or the paper's example.

Reads a model written by ``auv-symbolic linearise --out`` (``.json`` or
``.npz`` holding ``LinearDelayModel.to_dict()``), optionally selects states
and inputs by name, designs the law and writes, atomically,
``design.json`` (everything, names included), ``design.npz`` (P, P1, K,
K_w, A, the roots) and ``roots.png`` (the root map).

Examples
--------
``auv-symbolic design --paper --out out/paper``
``auv-symbolic design lin.json --states w q z_d theta --inputs delta_s --q 1 --r 10 --exosystem waves``
"""

from __future__ import annotations

import numpy as np

from ..errors import ArgumentValueError, DelaySpecError, ModelFileError, ShapeError
from ..app.arguments import name_list


def register(subparsers) -> None:
    p = subparsers.add_parser("design", help="design the optimal disturbance-suppression law",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("model", nargs="?", help="linear model file (.json, .npz or .mat from `linearise --out`)")
    p.add_argument("--paper", action="store_true", help="use the example of Liu et al. (2022), Section V")
    p.add_argument("--states", nargs="+", help="state names to keep (space or comma separated)")
    p.add_argument("--inputs", nargs="+", help="input names to keep")
    p.add_argument("--disturbances", nargs="+", help="disturbance channel names to keep")
    p.add_argument("--q", default="1", help="state weight: a scalar (times I) or n comma-separated diagonal entries")
    p.add_argument("--r", default="1", help="input weight: a scalar (times I) or p comma-separated diagonal entries")
    p.add_argument("--tau", type=float, help="override the model's delay (s), > 0")
    p.add_argument("--exosystem", choices=("paper", "waves", "none"), default=None,
                   help="disturbance model: the paper's G (default with --paper), JONSWAP waves onto "
                        "X_ext..N_ext (default for a vehicle model), or none")
    p.add_argument("--channels", nargs="+", help="plant disturbance channels the 'paper' exosystem drives "
                                                  "(default: the first two)")
    p.add_argument("--hs", type=float, default=1.0, help="waves: significant height (m)")
    p.add_argument("--tp", type=float, default=7.0, help="waves: peak period (s)")
    p.add_argument("--components", type=int, default=2, help="waves: number of harmonics")
    p.add_argument("--seed", type=int, default=0, help="waves: random seed")
    p.add_argument("--heading", type=float, default=0.0, help="waves: vehicle heading (rad)")
    p.add_argument("--depth", type=float, default=10.0, help="waves: vehicle depth (m)")
    p.add_argument("--speed", type=float, default=0.0, help="waves: forward speed for the encounter frequency (m/s)")
    p.add_argument("--roots", type=int, default=None,
                   help="open-loop characteristic roots to compute (default 2 n + 6)")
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


def build(args):
    """Model, weights and exosystem from the parsed arguments (no files written)."""
    from ..disturbance import Exosystem, Jonswap, wave_exosystem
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
        exo = wave_exosystem(Jonswap(hs=args.hs, tp=args.tp), n_components=args.components, seed=args.seed,
                             heading=args.heading, depth=args.depth, speed=args.speed)
    else:
        exo = None
    return lin, Q, R, exo


#: the files of ``design``'s output set
DESIGN_FILES = ("design.json", "design.npz", "roots.png")


def run(args) -> int:
    from .. import io
    from ..linear.delay_free import delay_free
    from ..gains import design_law
    from ..plotting.spectra import plot_law_spectrum

    io.check_output_set(args.out, DESIGN_FILES)  # a bad --out fails before the work, creating nothing
    lin, Q, R, exo = build(args)
    dfree = delay_free(lin)
    count = args.roots if args.roots is not None else 2 * lin.n_states + 6
    law = design_law(dfree, Q=Q, R=R, exosystem=exo, root_count=count)
    summary = law.to_dict()
    summary["model"] = lin.to_dict()
    fig = plot_law_spectrum(law)
    with io.output_set(args.out, "design", DESIGN_FILES) as files:
        io.atomic_write_json(files.path("design.json"), summary)
        io.atomic_save_npz(files.path("design.npz"), P=law.P, P1=law.P1, K=law.K, K_w=law.K_w, A=law.A,
                           A1=law.A1,
                           tau=np.array(law.tau), closed_loop_eigenvalues=law.closed_loop_eigenvalues,
                           uncontrolled_roots=law.uncontrolled_roots, open_loop_roots=law.open_loop_roots.roots,
                           state_names=np.array(law.state_names), input_names=np.array(law.input_names))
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
    print(f"wrote {out / 'design.json'}, {out / 'design.npz'}, {out / 'roots.png'}")
    return 0
