"""`ip_runtime.report.study`: the synthetic study, on runs made by benchmarks/bench_synthetic.py's campaign:
InversePrompt with a perfect validator and ten refinements is never below no validator at any planner error rate, and
the study's points, figure and report sections are written."""

from __future__ import annotations

import pytest

# ----------------------------------------------------------------------------- the measurement, checked
from support.benchmarks import benchmark  # noqa: E402

campaign = benchmark("bench_synthetic").campaign
from ip_runtime.report.tables import build_report, load_records  # noqa: E402


@pytest.mark.slow
def test_a_perfect_validator_with_ten_refinements_is_never_below_no_validator(tmp_path):
    """The study's check and its figure: at several planner error rates, InversePrompt with a perfect
    validator (and the default 10 refinements) succeeds at least as often as no validator in every cell."""
    from ip_runtime.report.render import write_report
    from ip_runtime.report.study import STUDY_PNG, study_points

    dirs = []
    for p in (0.1, 0.2, 0.3):
        dirs += campaign(tmp_path / f"p{p}", 8, {"inapplicable": p, "state": p},
                         ("no_validator", "inverse_prompt"))
    rep = build_report(load_records(dirs))
    success = {(c.model, c.method): c.success for c in rep.success if c.scenario is None}
    assert len(rep.models) == 3
    gaps = []
    for model in rep.models:
        ip, nv = success[(model, "inverse_prompt")], success[(model, "no_validator")]
        assert ip.n == nv.n == 8 and ip.k >= nv.k, (model, ip, nv)
        gaps.append(ip.k - nv.k)
    assert max(gaps) > 0  # the planner erred enough for the validator to matter
    points = study_points(rep)
    assert sorted({pt.planner for pt in points}) == [0.2, 0.4, 0.6]
    paths = write_report(rep, tmp_path / "report")
    assert paths[STUDY_PNG].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (tmp_path / "report" / "report.md").read_text(encoding="utf-8")
    assert "## Synthetic study" in md and "## Differences in success between methods" in md
