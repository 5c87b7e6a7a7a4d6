"""`ip_runtime.report.tables`: ip-report's figures from the hand-written records of `support.episode_records`: Wilson
intervals and rate formats, the method order, loading (directories read once, bad lines skipped, none given refused),
and every table's figures (success, accuracy, step confusion, cost, attempts) equal to values computed by hand."""

from __future__ import annotations

from pathlib import Path

import pytest
from support.episode_records import (
    fixture_records,
    run_dir,  # noqa: F401, F811  (a fixture)
)

from ip_runtime.core.errors import InputError
from ip_runtime.report.render import fmt_rate
from ip_runtime.report.tables import (
    CostRow,
    Rate,
    build_report,
    load_records,
    order_methods,
    wilson,
)


def test_wilson_known_values() -> None:
    assert wilson(15, 20) == pytest.approx((0.5313, 0.8881), abs=1e-4)
    assert wilson(14, 20) == pytest.approx((0.4810, 0.8545), abs=1e-4)
    assert wilson(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson(20, 20) == pytest.approx((0.8389, 1.0), abs=1e-4)
    assert wilson(1, 2) == pytest.approx((0.0945, 0.9055), abs=1e-4)
    with pytest.raises(ValueError):
        wilson(3, 2)
    assert fmt_rate(Rate(15, 20)) == "75% [53–89] (20)"
    assert fmt_rate(Rate(2, 3), 1, counts=True) == "2/3 = 66.7% [20.8–93.9]"
    assert fmt_rate(None) == "—"

def test_method_order() -> None:
    assert order_methods(["zeta", "inverse_prompt", "alpha", "no_validator", "self_correction",
                          "external_validator"]) == [
        "no_validator", "external_validator", "self_correction", "inverse_prompt", "alpha", "zeta"]

def test_load_dedupes_and_skips_bad_lines(run_dir: Path) -> None:
    recs = load_records([run_dir, run_dir / "1"])  # nested and repeated directories read once
    assert len(recs) == len(fixture_records())
    keys = {(r.domain, r.n, r.problem_id, r.method, r.model, r.seed) for r in recs}
    assert len(keys) == len(recs)

def test_figures_equal_hand_computed(run_dir: Path) -> None:
    rep = build_report(load_records([run_dir]))
    assert rep.models == ["m1", "m2"]
    assert rep.methods_of("m1") == ["no_validator", "self_correction", "inverse_prompt", "ip_ablation"]
    succ = {(c.model, c.scenario, c.method): c.success for c in rep.success}
    assert succ[("m1", ("blocksworld", 3), "inverse_prompt")] == Rate(15, 20)
    assert succ[("m1", ("blocksworld", 3), "no_validator")] == Rate(10, 20)
    assert succ[("m1", ("ballmoving", 4), "inverse_prompt")] == Rate(0, 10)
    assert succ[("m1", None, "inverse_prompt")] == Rate(15, 30)  # pooled average
    assert succ[("m1", None, "no_validator")] == Rate(15, 30)
    assert succ[("m2", None, "inverse_prompt")] == Rate(1, 1)

    acc = {(c.model, c.scenario, c.method): c for c in rep.accuracy}
    bw = acc[("m1", ("blocksworld", 3), "inverse_prompt")]
    assert (bw.tp, bw.tn, bw.fp, bw.fn, bw.m) == (12, 2, 3, 3, 20)
    assert bw.accuracy == Rate(14, 20)  # (12 + 2) / 20 = 70 %, Wilson [48.1, 85.5]
    assert acc[("m1", ("ballmoving", 4), "inverse_prompt")].accuracy == Rate(10, 10)
    assert acc[("m1", None, "inverse_prompt")].accuracy == Rate(24, 30)
    assert acc[("m1", ("blocksworld", 3), "no_validator")].accuracy is None

    conf = {(s.model, s.method, s.domain): s for s in rep.steps}
    sc = conf[("m1", "self_correction", "blocksworld")]
    assert (sc.true_accept, sc.false_accept, sc.true_reject, sc.false_reject) == (1, 3, 2, 1)
    assert sc.false_accept_rate == Rate(3, 5)  # 5 truly infeasible steps, 3 accepted
    assert sc.false_reject_rate == Rate(1, 2)  # 2 truly feasible steps, 1 rejected
    assert sc.accuracy == Rate(3, 7)
    # 3 steps with an inapplicable or ungroundable action, 2 of them accepted
    assert (sc.inapplicable, sc.accepted_inapplicable) == (3, 2) and sc.inapplicable_accept_rate == Rate(2, 3)
    assert conf[("m1", "self_correction", None)].steps == 7
    assert conf[("m1", "no_validator", None)].steps == 0

    cost = {(c.model, c.method): c for c in rep.cost}
    ip = cost[("m1", "inverse_prompt")]
    assert (ip.episodes, ip.solved, ip.errors) == (30, 15, 1)
    assert ip.lm_calls == 20 * 10 + 10 * 30
    assert ip.calls_per_solved == pytest.approx(500 / 15)
    assert ip.tokens_per_solved == pytest.approx((20 * 120 + 10 * 360) / 15)
    assert ip.mean_wall_s == pytest.approx((20 * 0.5 + 10 * 1.0) / 30)
    assert cost[("m1", "ip_ablation")].calls_per_solved == 0.0
    assert CostRow("m", "x", 3, 0, 0, 9, 0, 0, 0.0, 3).calls_per_solved is None  # nothing solved

    att = {(a.model, a.scenario, a.method): a for a in rep.attempts}
    a = att[("m1", ("blocksworld", 3), "inverse_prompt")]
    # attempts 1 + i % 3 over i = 0..19: seven 1s, seven 2s, six 3s
    assert a.mean == pytest.approx((7 * 1 + 7 * 2 + 6 * 3) / 20)
    assert att[("m1", ("ballmoving", 4), "inverse_prompt")].mean == 11

def test_load_records_needs_a_dir() -> None:
    with pytest.raises(InputError):
        load_records([])
