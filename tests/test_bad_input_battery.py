"""The bad inputs of issue 10 (items 1-3, 8) tried together: none ends in a raw exception or silently."""

from __future__ import annotations

import issue10_bad_inputs


def test_every_bad_input_ends_in_a_clear_package_error(capsys):
    counts, detail = issue10_bad_inputs.run()
    assert counts["tried"] >= 70
    assert counts["raw"] == 0 and counts["silent"] == 0, [d for d in detail if d[0] in ("raw", "silent")]
    assert counts["clear"] == counts["tried"]
    assert set(counts["valid_ok"].values()) == {0}   # --set crossflow.n_stations=21 works


def test_every_edge_case_ends_in_a_clear_package_error_and_none_hangs(capsys):
    # items 4-7 outside the simulator: wrong types, the domain in linearise, bounded work, the
    # command line's failures, malformed linear-model files (issue10_bad_inputs.run_edges)
    counts, detail = issue10_bad_inputs.run_edges()
    assert counts["tried"] >= 50
    assert counts["clear"] == counts["tried"], [d for d in detail if d[0] != "clear"]
