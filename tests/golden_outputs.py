"""Bit-for-bit comparison of the project's headline outputs between two source trees.

A refactor must not move a number. This script writes, with whatever
``auv_symbolic`` it imports, the outputs that stand for the whole pipeline:

* ``auv-symbolic demo``: ``results.json`` (wall times and build/run times
  dropped) and ``matrices.npz``;
* ``auv-symbolic reproduce-paper``: ``paper.json`` and ``runs.npz``;
* ``linearise_many`` at 1000 operating points (20 trims, each perturbed 50
  times with a fixed seed): the stacked A0, A1, B, D, C, tau and names.

and compares two such sets exactly (every float bit for bit), printing the
largest difference where they are not equal.

Usage::

    python tests/golden_outputs.py write DIR            # with the auv_symbolic on sys.path
    python tests/golden_outputs.py compare DIR_A DIR_B   # exit 1 if anything differs
    python tests/golden_outputs.py against GIT_REF       # both trees (a worktree for GIT_REF), then compare

Not a pytest module (it runs the demo twice, about a minute): run it by hand
before and after a change that claims to leave the numbers alone.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

#: keys whose values are timings (they differ from run to run)
_TIMING_KEYS = ("wall_times_s", "build_time", "compile_time", "run_time", "wall_time", "elapsed")


def _strip_timings(value):
    if isinstance(value, dict):
        return {k: _strip_timings(v) for k, v in value.items()
                if not any(k == t or k.endswith("_time") or k.endswith("_times_s") for t in _TIMING_KEYS)}
    if isinstance(value, list):
        return [_strip_timings(v) for v in value]
    return value


def _linearise_many_arrays(out: Path) -> None:
    import dataclasses

    import auv_symbolic as auv

    model = auv.build_model(auv.load_vehicle("nps_auv2"), delay=auv.StateDelay(tau=0.2, terms=("hydrodynamics",)))
    rng = np.random.default_rng(20261217)
    ops = []
    for speed in np.linspace(0.6, 1.8, 20):
        op = auv.trim(model, auv.StraightLevel(speed=float(speed), depth=10.0))
        for _ in range(50):
            dx = rng.normal(scale=[0, 0, 0.1, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05, 0.02, 0.02, 0.02])
            du = rng.normal(scale=[0.05, 0.05, 0.05, 0.05, 20.0])
            ops.append(dataclasses.replace(op, x=op.x + dx, u=op.u + du))
    lins = auv.linearise_many(model, ops)
    first = lins[0]
    np.savez(out / "linearise_many.npz",
             **{k: np.stack([getattr(m, k) for m in lins]) for k in ("A0", "A1", "B", "D", "C")},
             tau=np.array([m.tau for m in lins]),
             names=np.array([json.dumps([list(getattr(first, k)) for k in
                                         ("state_names", "input_names", "disturbance_names", "output_names")])]))


def write(out: Path) -> None:
    from auv_symbolic.cli import main

    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        if main(["demo", "--out", str(tmp / "demo")]) != 0:
            raise SystemExit("demo failed")
        if main(["reproduce-paper", "--out", str(tmp / "paper")]) != 0:
            raise SystemExit("reproduce-paper failed")
        results = _strip_timings(json.loads((tmp / "demo" / "results.json").read_text()))
        (out / "demo_results.json").write_text(json.dumps(results, indent=1, sort_keys=True))
        (out / "demo_matrices.npz").write_bytes((tmp / "demo" / "matrices.npz").read_bytes())
        paper = _strip_timings(json.loads((tmp / "paper" / "paper.json").read_text()))
        (out / "paper.json").write_text(json.dumps(paper, indent=1, sort_keys=True))
        (out / "paper_runs.npz").write_bytes((tmp / "paper" / "runs.npz").read_bytes())
    _linearise_many_arrays(out)


def _diff_json(a, b, path: str, report: list[str]) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                report.append(f"{path}/{k}: only in {'B' if k not in a else 'A'}")
            else:
                _diff_json(a[k], b[k], f"{path}/{k}", report)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            report.append(f"{path}: length {len(a)} vs {len(b)}")
        for i, (x, y) in enumerate(zip(a, b)):
            _diff_json(x, y, f"{path}[{i}]", report)
    elif isinstance(a, float) and isinstance(b, float):
        if not (a == b or (math.isnan(a) and math.isnan(b))):
            report.append(f"{path}: {a!r} vs {b!r} (rel {abs(a - b) / max(abs(a), abs(b), 1e-300):.2e})")
    elif a != b:
        report.append(f"{path}: {a!r} vs {b!r}")


def _diff_npz(a: Path, b: Path, report: list[str]) -> None:
    with np.load(a) as za, np.load(b) as zb:
        for k in sorted(set(za.files) | set(zb.files)):
            if k not in za.files or k not in zb.files:
                report.append(f"{a.name}:{k}: only in {'B' if k not in za.files else 'A'}")
                continue
            x, y = za[k], zb[k]
            if x.shape != y.shape or x.dtype != y.dtype:
                report.append(f"{a.name}:{k}: {x.shape} {x.dtype} vs {y.shape} {y.dtype}")
            elif x.dtype.kind in "fc":
                if not np.array_equal(x, y, equal_nan=True):
                    d = float(np.nanmax(np.abs(x - y)))
                    report.append(f"{a.name}:{k}: max abs difference {d:.3e}")
            elif not np.array_equal(x, y):
                report.append(f"{a.name}:{k}: differs")


def compare(a: Path, b: Path) -> int:
    report: list[str] = []
    for name in ("demo_results.json", "paper.json"):
        _diff_json(json.loads((a / name).read_text()), json.loads((b / name).read_text()), name, report)
    for name in ("demo_matrices.npz", "paper_runs.npz", "linearise_many.npz"):
        _diff_npz(a / name, b / name, report)
    if report:
        print(f"{len(report)} differences between {a} and {b}:")
        print("\n".join(report))
        return 1
    print(f"identical: demo results.json (timings aside) and matrices.npz, paper.json and runs.npz, "
          f"linearise_many at 1000 points ({a} = {b})")
    return 0


def against(ref: str) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        tree = tmp / "tree"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), ref], check=True,
                       capture_output=True)
        try:
            for label, src in (("A", tree), ("B", ROOT)):
                env = {**os.environ, "PYTHONPATH": str(src), "MPLBACKEND": "Agg"}
                subprocess.run([sys.executable, str(HERE / "golden_outputs.py"), "write", str(tmp / label)],
                               check=True, env=env, cwd=str(src))
            print(f"A = {ref}, B = the working tree")
            return compare(tmp / "A", tmp / "B")
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], check=False)


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "write":
        write(Path(sys.argv[2]))
    elif len(sys.argv) == 4 and sys.argv[1] == "compare":
        raise SystemExit(compare(Path(sys.argv[2]), Path(sys.argv[3])))
    elif len(sys.argv) == 3 and sys.argv[1] == "against":
        raise SystemExit(against(sys.argv[2]))
    else:
        raise SystemExit(__doc__)
