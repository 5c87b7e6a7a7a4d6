"""Verified plans in the run viewer, rendered by headless Chromium: the overview's verification tables, and a verified
plan shown like an attempt, its first inapplicable step marked as a false accept."""

from __future__ import annotations

import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest
from support.scripted import oracle_for
from support.verify import _accept_all, blocksworld_corpus, composed, factory, records

from ip_runtime.verify import run


@pytest.mark.browser
def test_browser_a_verified_plan_shows_like_an_attempt(tmp_path):
    from support.browser import dump

    from ip_runtime.view import build_view

    d, problems, manifest, known = blocksworld_corpus(tmp_path, count=1)
    run(composed([f"plans={manifest}", "method=self_correction", f"run_dir={tmp_path / 'r'}", "progress=false"]),
        lm_factory=factory(_accept_all(oracle_for(d, problems))))
    page = build_view([tmp_path / "r"])
    recs = list(records(tmp_path / "r").values())
    overview = dump(page)
    assert overview.by_class("t-verify-plans", "table") and overview.by_class("t-verify-steps", "table")
    from ip_runtime.view import collect

    data = collect([tmp_path / "r"])
    ep = next(e for e in data.episodes if not e.verification.valid and e.verification.first_invalid_step < len(e.record.plan))
    dom = dump(page, f"episode/{ep.index}")
    assert dom.by_id("episode")["data-key"] == ep.key == ep.verification.key
    assert len(dom.by_class("attempt")) == 1 and len(dom.by_class("step")) == len(ep.record.plan)
    assert len(dom.by_class("false-accept", "div")) == 1  # the first inapplicable step, accepted
    assert dom.by_id("final-plan") is not None and len(recs) == len(data.episodes)
