"""Success against cost (issue 22, deliverable 8): ip-report's points and Pareto frontier per domain, and the
viewer's overview, over synthetic episode records written as JSON lines. The computed frontier is checked,
not pixels; the PNG only for being one."""

from __future__ import annotations

import csv
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

from ip_runtime.cli.report import report_main  # noqa: E402
from ip_runtime.records.episode import INFRASTRUCTURE, EpisodeRecord  # noqa: E402
from ip_runtime.report.frontier import frontier_points, pareto  # noqa: E402
from ip_runtime.report.tables import wilson  # noqa: E402

MODEL = "local/smollm2"
# domain -> method -> (episodes, solved, tokens per episode, calls per episode)
PLAN = {
    "blocksworld": {
        "no_validator": (10, 3, 1000, 5),
        "llm_modulo": (10, 3, 1000, 5),  # the same point as no_validator: neither dominates the other
        "self_consistency": (10, 3, 1500, 8),  # dearer than no_validator on both axes, no more successful
        "self_correction": (10, 5, 5000, 10),  # dearer in tokens than inverse_prompt and less successful
        "inverse_prompt": (10, 6, 4000, 20),
        "tree_search": (10, 9, 20000, 60),
    },
    "gripper": {
        "inverse_prompt": (4, 2, 100, 3),
        "no_validator": (4, 1, 200, 3),
    },
}
ON_TOKENS = {("blocksworld", m) for m in ("no_validator", "llm_modulo", "inverse_prompt", "tree_search")} | {
    ("gripper", "inverse_prompt")}
ON_CALLS = {("blocksworld", m) for m in ("no_validator", "llm_modulo", "self_correction", "inverse_prompt",
                                         "tree_search")} | {("gripper", "inverse_prompt")}
PNG = b"\x89PNG\r\n\x1a\n"


def records() -> list[EpisodeRecord]:
    out = []
    for domain, methods in PLAN.items():
        for method, (episodes, solved, tokens, calls) in methods.items():
            for k in range(episodes):
                out.append(EpisodeRecord(domain=domain, n=3, problem_id=f"p{k:02d}", seed=0, method=method, model=MODEL,
                                         success=k < solved, validator_accepted=None, attempts=1, plan=[],
                                         lm_calls=calls, prompt_tokens=tokens - 100, completion_tokens=100,
                                         reasoning_tokens=40 if method == "tree_search" else 0))
    # an episode that did not run: in no rate and no mean (its cost is the cost table's)
    out.append(EpisodeRecord(domain="blocksworld", n=3, problem_id="p99", seed=0, method="inverse_prompt", model=MODEL,
                             success=False, validator_accepted=None, attempts=0, plan=[], lm_calls=1,
                             prompt_tokens=999_999, error=INFRASTRUCTURE + "LMTimeoutError: timed out"))
    return out


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("frontier")
    (d / "episodes.jsonl").write_text("".join(r.model_dump_json() + "\n" for r in records()), encoding="utf-8")
    return d


def test_pareto_keeps_what_nothing_dominates():
    assert pareto([(1, 0.3), (1, 0.3), (2, 0.3), (3, 0.2), (4, 0.9)]) == [True, True, False, False, True]
    assert pareto([(5, 0.5)]) == [True] and pareto([]) == []


def test_the_points_and_the_frontier_per_domain():
    points = frontier_points(records())
    assert {(p.domain, p.method) for p in points} == {(d, m) for d, ms in PLAN.items() for m in ms}
    assert {(p.domain, p.method) for p in points if p.on_tokens_frontier} == ON_TOKENS
    assert {(p.domain, p.method) for p in points if p.on_calls_frontier} == ON_CALLS
    ip = next(p for p in points if (p.domain, p.method) == ("blocksworld", "inverse_prompt"))
    assert (ip.success.k, ip.success.n, ip.not_run) == (6, 10, 1)  # the infrastructure error is in neither
    assert (ip.mean_tokens, ip.mean_calls) == (4000, 20)
    ts = next(p for p in points if p.method == "tree_search")
    assert ts.label == "Tree search" and ts.mean_reasoning_tokens == 40


def test_ip_report_writes_the_frontier_with_its_points(run_dir, tmp_path):
    out = tmp_path / "report"
    assert report_main([str(run_dir), "--out", str(out), "-q"]) == 0
    rows = list(csv.DictReader((out / "frontier.csv").open(encoding="utf-8")))
    assert {(r["domain"], r["method"]) for r in rows if r["frontier_tokens"] == "1"} == ON_TOKENS
    assert {(r["domain"], r["method"]) for r in rows if r["frontier_calls"] == "1"} == ON_CALLS
    row = next(r for r in rows if (r["domain"], r["method"]) == ("blocksworld", "self_correction"))
    lo, hi = wilson(5, 10)
    assert (int(row["successes"]), int(row["episodes"]), float(row["mean_tokens"])) == (5, 10, 5000)
    assert (float(row["ci_low"]), float(row["ci_high"])) == (round(lo, 6), round(hi, 6))
    assert (out / "frontier.png").read_bytes()[:8] == PNG
    md = (out / "report.md").read_text(encoding="utf-8")
    assert "## Success against cost" in md and "![success against cost per domain](frontier.png)" in md
    assert "Frontier by tokens: No validator → LLM-Modulo → InversePrompt → Tree search." in md
    # the new methods have readable names in Table I and in the cost table
    table1 = md.split("## Table I: success rate", 1)[1].split("\n\n", 2)[1].splitlines()[0]
    for label in ("Tree search", "LLM-Modulo", "Self-consistency", "Self-corr. w/o IP"):
        assert label in table1
    cost = md.split("## Cost", 1)[1]
    assert "| Tree search | 10 | 0 | 9 | 0 | 600 |" in cost and "| 200,000 | 400 |" in cost  # tokens, of which reasoning
    assert "| Self-consistency | 10 |" in cost


def test_the_viewer_draws_the_frontier_on_the_overview(run_dir, tmp_path):
    from ip_runtime.view import build_view

    page = build_view([run_dir], tmp_path / "view")
    html = page.read_text(encoding="utf-8")
    template = html.split('<template id="frontier-plot">', 1)[1].split("</template>", 1)[0]
    panels = re.findall(r'<svg class="plot frontier-plot"[^>]*data-domain="(\w+)" data-kind="(\w+)"', template)
    assert sorted(panels) == sorted((d, k) for d in PLAN for k in ("tokens", "calls"))
    for domain, kind, expected in [(d, k, on) for d in PLAN for k, on in (("tokens", ON_TOKENS), ("calls", ON_CALLS))]:
        svg = re.search(rf'data-domain="{domain}" data-kind="{kind}".*?</svg>', template, re.S).group(0)
        shown = dict(re.findall(r'<g class="fpoint" data-method="(\w+)"[^>]*data-frontier="(\d)"', svg))
        assert set(shown) == set(PLAN[domain])
        assert {m for m, on in shown.items() if on == "1"} == {m for d, m in expected if d == domain}
    assert html.count('"id":"frontier"') == len(PLAN)  # one table per domain in the overview's data
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        return
    proc = subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                           "--no-first-run", "--user-data-dir=" + str(tmp_path / ".chromium-profile"),
                           "--virtual-time-budget=4000", "--dump-dom", page.resolve().as_uri()],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rendered = proc.stdout.split('<main id="app"', 1)[1].split("<template", 1)[0]  # not the templates
    assert 'id="frontier-head"' in rendered
    assert rendered.count('class="fpoint"') == 2 * sum(len(ms) for ms in PLAN.values())
    assert rendered.count(' t-frontier"') == len(PLAN)


def test_ip_report_draws_a_method_that_solved_all_or_none(tmp_path):
    """10/10 and 0/3: Wilson's bounds are exactly 1 and 0 there (a rounding of them once gave the error bar
    a negative length, and ip-report a matplotlib traceback, on the README's first look)."""
    assert wilson(10, 10)[1] == 1.0 and wilson(0, 3)[0] == 0.0 and wilson(13, 13)[1] == 1.0
    rows = [EpisodeRecord(domain="blocksworld", n=3, problem_id=f"p{k:02d}", seed=0, method=method, model=MODEL,
                          success=solved, validator_accepted=None, attempts=1, plan=[], lm_calls=3,
                          prompt_tokens=100, completion_tokens=10)
            for method, count, solved in (("external_validator", 10, True), ("no_validator", 3, False))
            for k in range(count)]
    (tmp_path / "episodes.jsonl").write_text("".join(r.model_dump_json() + "\n" for r in rows), encoding="utf-8")
    out = tmp_path / "report"
    assert report_main([str(tmp_path), "--out", str(out), "-q"]) == 0
    assert (out / "frontier.png").read_bytes()[:8] == PNG
    got = {r["method"]: (r["ci_low"], r["ci_high"]) for r in csv.DictReader((out / "frontier.csv").open())}
    assert got["external_validator"][1] == "1.0" and got["no_validator"][0] == "0.0"
