"""`ip_runtime.report.calibration`: the confusion of steps judged from the true state, on synthetic runs made by
benchmarks/bench_synthetic.py's campaign: the report's false-accept and false-reject rates hold the synthetic
validators' configured ones within their intervals, Table II is exact for a perfect validator, and the section is
rendered once, naming its model."""

from __future__ import annotations

import pytest

# ----------------------------------------------------------------------------- the measurement, checked
from support.benchmarks import benchmark  # noqa: E402

campaign = benchmark("bench_synthetic").campaign
from ip_runtime.report.calibration import true_state_confusion  # noqa: E402
from ip_runtime.report.render import render_markdown  # noqa: E402
from ip_runtime.report.tables import build_report, load_records  # noqa: E402


@pytest.mark.slow
def test_the_report_shows_the_validators_configured_error_rates(tmp_path):
    """Only a planner that proposes inapplicable actions, and validators that err at known rates: on the steps
    judged from the true state, the report's false-accept and false-reject rates are the configured ones, and
    Table II is exact for the perfect validator."""
    rates = {"inapplicable": 0.3, "false_accept": 0.2, "false_reject": 0.1}
    dirs = campaign(tmp_path / "err", 12, rates, ("self_correction", "inverse_prompt"))
    perfect = campaign(tmp_path / "perfect", 6, {"inapplicable": 0.3, "state": 0.2}, ("inverse_prompt",))
    for s in true_state_confusion(load_records(dirs)):
        for rate, want in ((s.false_accept_rate, 0.2), (s.false_reject_rate, 0.1)):
            lo, hi = rate.interval
            assert rate.n >= 40 and lo <= want <= hi, (s.method, rate, want)
    rep = build_report(load_records(perfect))
    acc = next(c for c in rep.accuracy if c.scenario is None)
    assert acc.fp == acc.fn == 0 and acc.accuracy.k == acc.m  # accepted exactly when the plan succeeded
    rep.true_state_steps = true_state_confusion(load_records(dirs))
    md = render_markdown(rep)
    assert "judged from the true state" not in md or "synthetic(" in md
    # the section is rendered for the model whose steps it holds, and names it
    rep = build_report(load_records(dirs))
    rep.true_state_steps = true_state_confusion(load_records(dirs))
    md = render_markdown(rep)
    assert md.count("## Validator per step, judged from the true state — synthetic(") == 1, md[-3000:]
