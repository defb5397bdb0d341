"""``auv-symbolic bench pipeline`` runs end to end (fresh processes, cold and warm cache, peers) and
reports every stage; the figures themselves are the benchmark's business, not a test's."""

from __future__ import annotations

import pytest

from auv_symbolic.bench.pipeline import STAGES, run_bench


@pytest.mark.slow
def test_bench_pipeline_reports_every_stage_and_error(tmp_path):
    lines: list[str] = []
    results = run_bench(repeat=1, rtols=(1e-6,), cache_dir=str(tmp_path / "cache"), echo=lines.append)
    text = "\n".join(lines)
    for stage in STAGES:
        assert stage in results["ours_cold"] and stage in results["ours_warm"] and stage in results["peer"]
        assert stage in text
    assert results["warm_builds"] == []  # a warm cache builds nothing
    assert results["error_linearise_ours"] < 1e-13 < results["error_linearise_peer"]
    assert results["error_simulate_ours"] < 1e-6
    assert "targets:" in text and "compile, cold cache" in text
