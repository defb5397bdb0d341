"""The bad inputs of issue 10 (items 1-3, 8) tried together: none ends in a raw exception or silently."""

from __future__ import annotations

import issue10_bad_inputs


def test_every_bad_input_ends_in_a_clear_package_error(capsys):
    counts, detail = issue10_bad_inputs.run()
    assert counts["tried"] >= 70
    assert counts["raw"] == 0 and counts["silent"] == 0, [d for d in detail if d[0] in ("raw", "silent")]
    assert counts["clear"] == counts["tried"]
    assert set(counts["valid_ok"].values()) == {0}   # --set crossflow.n_stations=21 works
