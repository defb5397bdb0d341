"""Whole output sets (issue 10, item 7): a command's files replace its output directory whole.

Before, each file was atomic but the set was not: an interrupted or repeated
``demo --out D`` left a new ``responses.png`` beside an old ``results.json``,
and an output name blocked by a directory failed with ``IsADirectoryError``
after part of the output was written. Now every command writes into a
temporary sibling of ``--out`` and the finished set takes its place at the end
(:func:`auv_symbolic.io.output_set`); the slow test interrupts ``demo --out D``
with SIGINT at random moments over an existing result.
"""

from __future__ import annotations

import hashlib
import json
import os
import random
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from auv_symbolic import io as aio
from auv_symbolic.cli import main
from auv_symbolic.errors import OutputError
from auv_symbolic.io import MANIFEST, atomic_write_text, check_output_set, output_set

ROOT = Path(__file__).resolve().parents[1]


def write_set(target, contents: dict, command="test"):
    with output_set(target, command, list(contents)) as out:
        for name, text in contents.items():
            atomic_write_text(out.path(name), text)
    return out


def listing(path: Path) -> list[str]:
    return sorted(p.name for p in path.iterdir())


def dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_a_new_set_goes_into_place_with_its_manifest(tmp_path):
    out = write_set(tmp_path / "a" / "b", {"x.txt": "1", "y.txt": "2"})
    target = tmp_path / "a" / "b"
    assert out.written == [target.resolve() / "x.txt", target.resolve() / "y.txt"]
    assert listing(target) == [MANIFEST, "x.txt", "y.txt"]
    manifest = json.loads((target / MANIFEST).read_text())
    assert manifest["command"] == "test"
    assert manifest["files"]["x.txt"] == {"bytes": 1, "sha256": hashlib.sha256(b"1").hexdigest()}
    assert listing(tmp_path / "a") == ["b"]  # no temporary directory left


def test_the_old_set_is_replaced_whole(tmp_path):
    target = tmp_path / "out"
    write_set(target, {"x.txt": "old", "gone.txt": "old"})
    write_set(target, {"x.txt": "new", "y.txt": "new"})
    assert listing(target) == [MANIFEST, "x.txt", "y.txt"]  # gone.txt belonged to the old set only
    assert (target / "x.txt").read_text() == "new"
    assert listing(tmp_path) == ["out"]


@pytest.mark.parametrize("exchange", [True, False], ids=["renameat2-exchange", "two-renames"])
def test_a_failure_inside_the_block_leaves_the_old_set_and_no_temporary_directory(tmp_path, monkeypatch,
                                                                                  exchange):
    if not exchange:
        monkeypatch.setattr(aio, "_exchange", lambda a, b: False)
    target = tmp_path / "out"
    write_set(target, {"x.txt": "old"})
    with pytest.raises(RuntimeError, match="boom"):
        with output_set(target, "test", ["x.txt"]) as out:
            atomic_write_text(out.path("x.txt"), "half")
            raise RuntimeError("boom")
    assert (target / "x.txt").read_text() == "old" and listing(tmp_path) == ["out"]
    write_set(target, {"x.txt": "new"})  # and the replacement works on this path too
    assert (target / "x.txt").read_text() == "new" and listing(tmp_path) == ["out"]


def test_entries_outside_the_set_move_into_the_new_one(tmp_path):
    # the default --out of sweep, design and reproduce-paper lie inside the demo's
    demo = tmp_path / "auv_symbolic_out"
    write_set(demo, {"results.json": "1"}, "demo")
    write_set(demo / "sweep", {"sweep.json": "1"}, "sweep")
    (demo / "notes.txt").write_text("mine")
    write_set(demo, {"results.json": "2"}, "demo")
    assert listing(demo) == [MANIFEST, "notes.txt", "results.json", "sweep"]
    assert (demo / "sweep" / "sweep.json").read_text() == "1" and (demo / "notes.txt").read_text() == "mine"


def test_a_directory_that_is_no_output_set_is_refused_before_any_work(tmp_path):
    (tmp_path / "README.md").write_text("a user's file")
    with pytest.raises(OutputError, match=r"holds files that are not an auv-symbolic output set \(README\.md\)"):
        check_output_set(tmp_path, ["results.json"])
    # an empty directory, or one holding only the command's files (a set written before manifests), is taken
    legacy = tmp_path / "legacy"
    legacy.mkdir()
    (legacy / "results.json").write_text("old")
    write_set(legacy, {"results.json": "new"})
    assert (legacy / "results.json").read_text() == "new"


def test_a_file_of_the_set_blocked_by_a_directory_is_an_error_before_the_work(tmp_path):
    target = tmp_path / "out"
    target.mkdir()
    (target / "results.json").mkdir()
    with pytest.raises(OutputError, match=r"results\.json'.*a directory of that name is in the way"):
        check_output_set(target, ["results.json", "report.md"])


def test_a_killed_run_is_cleaned_up_by_the_next_one(tmp_path):
    target = tmp_path / "out"
    write_set(target, {"x.txt": "old"})
    pid = dead_pid()
    partial = tmp_path / f".out.auv-new-{pid}-abcd"
    partial.mkdir()
    (partial / "x.txt").write_text("half")
    running = tmp_path / f".out.auv-new-{os.getppid()}-efgh"  # a live process's run is left alone
    running.mkdir()
    check_output_set(target, ["x.txt"])
    assert listing(tmp_path) == [running.name, "out"]


def test_a_run_killed_between_the_two_renames_gets_the_old_set_back(tmp_path):
    # the fallback without renameat2: SIGINT is held back there, SIGKILL is not
    target = tmp_path / "out"
    write_set(target, {"x.txt": "old"})
    aside = tmp_path / f".out.auv-old-{dead_pid()}-abcd"
    os.rename(target, aside)
    check_output_set(target, ["x.txt"])
    assert (target / "x.txt").read_text() == "old" and listing(tmp_path) == ["out"]


def test_a_symbolic_link_keeps_pointing_at_the_set(tmp_path):
    real = tmp_path / "real"
    write_set(real, {"x.txt": "old"})
    link = tmp_path / "link"
    link.symlink_to(real)
    write_set(link, {"x.txt": "new"})
    assert link.is_symlink() and (link / "x.txt").read_text() == "new" and (real / "x.txt").read_text() == "new"


def test_signals_are_held_back_only_for_the_block_and_then_delivered():
    reached = False
    with pytest.raises(KeyboardInterrupt):
        with aio._signals_held():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # delivered to the recording handler: no KeyboardInterrupt here
            reached = True
    assert reached and signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_cli_an_output_name_blocked_by_a_directory_is_one_line_and_nothing_written(tmp_path, capsys):
    out = tmp_path / "paper"
    out.mkdir()
    (out / "design.json").mkdir()  # the reproducer: IsADirectoryError after part of the output
    assert main(["design", "--paper", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "design.json" in err and "in the way" in err
    assert listing(out) == ["design.json"] and listing(tmp_path) == ["paper"]


def test_cli_design_twice_replaces_the_set(tmp_path, capsys):
    out = tmp_path / "paper"
    assert main(["design", "--paper", "--out", str(out)]) == 0
    first = json.loads((out / MANIFEST).read_text())
    assert main(["design", "--paper", "--q", "2", "--out", str(out)]) == 0
    second = json.loads((out / MANIFEST).read_text())
    assert set(first["files"]) == set(second["files"]) == {"design.json", "design.npz", "design.m", "roots.png"}
    assert first["files"]["design.json"]["sha256"] != second["files"]["design.json"]["sha256"]
    assert listing(tmp_path) == ["paper"]


# --------------------------------------------------------------------------------------
# SIGINT at random moments during `demo --out D` over an existing result
# --------------------------------------------------------------------------------------
#: tries of the slow test (the issue asks for at least 20)
SIGINT_TRIES = int(os.environ.get("AUV_SYMBOLIC_SIGINT_TRIES", "20"))
#: seconds the test hook sleeps before each file, so that many moments fall in the writing phase
FILE_DELAY = 0.25
DEMO_SET = {"responses.png", "roots.png", "amplitude_sweep.png", "waves.png", "decay.png", "manoeuvres.png",
            "results.json", "matrices.npz", "margins.json", "report.md"}


def demo(out: Path, t_end: float, delay: float = 0.0) -> subprocess.Popen:
    env = dict(os.environ, AUV_SYMBOLIC_TEST_OUTPUT_DELAY=str(delay), PYTHONPATH=str(ROOT), MPLBACKEND="Agg")
    return subprocess.Popen([sys.executable, "-m", "auv_symbolic.cli", "demo", "--quiet", "--t-end", str(t_end),
                             "--out", str(out)], cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)


def whole_set(out: Path) -> tuple[str, float]:
    """(manifest text, t_end of results.json) if ``out`` holds one complete demo set; AssertionError otherwise."""
    manifest_text = (out / MANIFEST).read_text()
    manifest = json.loads(manifest_text)
    assert set(manifest["files"]) == DEMO_SET, manifest["files"].keys()
    assert {p.name for p in out.iterdir()} == DEMO_SET | {MANIFEST}
    for name, entry in manifest["files"].items():
        data = (out / name).read_bytes()
        assert len(data) == entry["bytes"] and hashlib.sha256(data).hexdigest() == entry["sha256"], name
    return manifest_text, json.loads((out / "results.json").read_text())["config"]["t_end"]


def writing_started(parent: Path, name: str) -> bool:
    return any(p.name.startswith(f".{name}.auv-new-") for p in parent.iterdir())


@pytest.mark.slow
def test_sigint_at_random_moments_during_demo_leaves_the_old_set_or_the_new_one(tmp_path):
    rng = random.Random(20261217)
    base = tmp_path / "base"
    start = time.perf_counter()
    first = demo(base, 2.0, FILE_DELAY)
    write_start = None
    while first.poll() is None:
        if write_start is None and writing_started(tmp_path, "base"):
            write_start = time.perf_counter()
        time.sleep(0.02)
    end = time.perf_counter()
    assert first.returncode == 0, first.stderr.read()
    old_manifest, old_t_end = whole_set(base)
    compute, writing = write_start - start, end - write_start
    moments = ["compute" if k % 4 == 0 else "writing" for k in range(SIGINT_TRIES)]
    delays = [rng.uniform(0.0, compute if m == "compute" else 1.6 * writing) for m in moments]

    def one_try(k: int):
        parent = tmp_path / f"try{k}"
        parent.mkdir()
        out = parent / "D"
        subprocess.run(["cp", "-a", str(base), str(out)], check=True)
        run = demo(out, 3.0, FILE_DELAY)
        began = time.perf_counter()
        if moments[k] == "writing":  # from the start of the writing to a little past its end
            while run.poll() is None and not writing_started(parent, "D") and time.perf_counter() - began < 900:
                time.sleep(0.01)
        time.sleep(delays[k])
        run.send_signal(signal.SIGINT)
        try:
            run.wait(timeout=120)
        except subprocess.TimeoutExpired:
            run.kill()
            return f"try {k}: demo did not end within 120 s of SIGINT (a hang)"
        try:
            manifest, t_end = whole_set(out)
        except (AssertionError, OSError, ValueError) as exc:
            return f"try {k} ({moments[k]}, {delays[k]:.2f} s): D holds no whole set: {exc!r}"
        if not ((manifest == old_manifest and t_end == old_t_end) or t_end == 3.0):
            return f"try {k}: a mix"
        check_output_set(out, sorted(DEMO_SET))  # what the next run does first: leftovers of a dead run go
        if listing(parent) != ["D"]:
            return f"try {k}: left {listing(parent)}"
        return moments[k], "old" if manifest == old_manifest else "new", run.returncode

    with ThreadPoolExecutor(2) as pool:  # two at a time: each try runs the demo's computation first
        outcomes = list(pool.map(one_try, range(SIGINT_TRIES)))
    failures = [o for o in outcomes if isinstance(o, str)]
    assert not failures, failures
    kinds = {(m, o) for m, o, _ in outcomes}
    print(f"{len(outcomes)} tries: " + ", ".join(f"{m}->{o}: {sum(1 for x in outcomes if x[:2] == (m, o))}"
                                                 for m, o in sorted(kinds)))
    assert ("writing", "old") in kinds  # the moments did fall in the writing phase


def test_figures_drawn_side_by_side_are_the_figures_drawn_in_turn(tmp_path):
    """atomic_savefigs (forked children on Linux) writes the bytes atomic_savefig writes, and a figure
    that cannot be drawn is an OutputError naming the cause."""
    from auv_symbolic.errors import OutputError
    from auv_symbolic.io import atomic_savefig, atomic_savefigs
    from auv_symbolic.plotting._figure import new_figure

    figures = []
    for k in range(5):
        fig, ax = new_figure()
        ax.plot([0, 1, 2], [0, k, k * k])
        ax.set_xlabel("t (s)")
        figures.append(fig)
    together = atomic_savefigs([(fig, tmp_path / f"f{k}.png") for k, fig in enumerate(figures)])
    assert [p.name for p in together] == [f"f{k}.png" for k in range(5)]
    for k, fig in enumerate(figures):
        alone = atomic_savefig(fig, tmp_path / f"alone{k}.png")
        assert (tmp_path / f"f{k}.png").read_bytes() == alone.read_bytes()
    broken, ax = new_figure()
    ax.plot([0, 1], [0, 1])
    ax.set_xlabel("$\\frac{unbalanced$")  # mathtext fails when drawn
    for pairs in ([(figures[0], tmp_path / "g0.png"), (broken, tmp_path / "g1.png")],   # in a child
                  [(broken, tmp_path / "h0.png"), (figures[0], tmp_path / "h1.png")],   # in this process
                  [(broken, tmp_path / "i0.png")]):                                     # alone
        with pytest.raises(OutputError, match="cannot write the figures: ValueError"):
            atomic_savefigs(pairs)
