"""The run viewer: data gathered from real (scripted-model) runs, the page in a real headless Chromium.

The browser tests drive Debian's `chromium` (`--headless --dump-dom`): the page renders, filters chosen
through the URL hash select the right episodes, an episode opens with its attempts and steps, its calls
list equals the transcript, and the DOM's counts equal episodes.jsonl. They skip, with a reason, where no
Chromium is installed (scripts/setup.sh installs it as root where apt-get exists).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

import pytest

from ip_runtime.records.episode import read_jsonl
from ip_runtime.sim.model import canonical
from ip_runtime.view import PAGE, align_calls, build_view, collect
from synthetic_runs import make_run

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
SECRET = "sk-viewer-test-0123456789abcdef"


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two real runs (InversePrompt with mistakes, and No validator) in a sweep-shaped folder."""
    root = tmp_path_factory.mktemp("sweep")
    make_run(root / "0", "blocksworld", 3, 4, "inverse_prompt", modes=["wrong_state", "false_accept", "bad_translation", "ok"])
    make_run(root / "1", "blocksworld", 3, 2, "no_validator")
    return root


def records(root: Path) -> list[dict]:
    return [r for f in sorted(root.rglob("episodes.jsonl")) for r in read_jsonl(f)]


def transcript(root: Path) -> list[dict]:
    return [r for f in sorted(root.rglob("transcripts.jsonl")) for r in read_jsonl(f)]


# ------------------------------------------------------------------------------------------------ data


def test_the_fixture_has_what_the_viewer_must_show(sweep: Path) -> None:
    recs = records(sweep)
    assert len(recs) == 6
    assert any(r["attempts"] > 1 for r in recs), "a re-plan after a rejected step"
    assert any(s["verdict"] is True and not s["claimed_state_correct"] for r in recs for s in r["steps"]), "a false accept"
    assert any(r["translation_ok"] is False for r in recs), "a wrong translation"
    assert not any(r["error"] for r in recs)


def test_collect_counts_every_episode_once_with_its_calls(sweep: Path) -> None:
    data = collect([sweep, sweep / "0"])  # a nested directory given again is read once
    recs = records(sweep)
    assert len(data.episodes) == len(recs)
    lines = transcript(sweep)
    for ep in data.episodes:
        mine = [c for c in lines if c["tags"]["episode"] == ep.key]
        assert len(ep.calls) == len(mine) == ep.record.lm_calls > 0


def _action_in(call: dict) -> str | None:
    m = re.search(r"\[\[ ## action ## \]\]\n(.*?)\n", call["messages"][-1]["content"] + "\n")
    return canonical(m.group(1).strip().strip('"')) if m else None


def test_calls_align_with_the_steps_they_served(sweep: Path) -> None:
    for ep in collect([sweep]).episodes:
        steps = ep.record.steps
        where = align_calls(steps, ep.calls)
        assert len(where) == len(ep.calls)
        for call, w in zip(ep.calls, where):
            step = call["tags"]["step"]
            if step == "translate":
                assert w["phase"] == "translate"
                continue
            if w["step"] is None:
                assert w["phase"] in ("plan", "goal"), (step, w)
                continue
            rec = steps[w["step"]]
            assert w["attempt"] == rec.attempt
            if step in ("plan_next", "replan_next"):
                assert canonical(json.loads(call["response"])["action"]) == rec.action
            else:  # a validator call checks the action of its step
                assert _action_in(call) in (None, rec.action), (step, rec.action)
        # every validated step got its planner call
        planned = {w["step"] for w, c in zip(where, ep.calls) if c["tags"]["step"] in ("plan_next", "replan_next")}
        assert planned - {None} == set(range(len(steps)))


def test_page_files_and_no_secret_anywhere(sweep: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    run = tmp_path / "run"
    shutil.copytree(sweep / "0", run)
    lines = (run / "transcripts.jsonl").read_text().splitlines()
    first = json.loads(lines[0])
    # a transcript never holds a key; if one ever did, the page must not show it
    first["config"] = {**first.get("config", {}), "api_key": SECRET}
    first["response"] = f"{first['response']} {SECRET}"
    (run / "transcripts.jsonl").write_text("\n".join([json.dumps(first), *lines[1:]]) + "\n")
    monkeypatch.setenv("VIEWER_TEST_API_KEY", SECRET)
    page = build_view([run])
    assert page == run / PAGE
    files = [page, *sorted((run / "view_files").rglob("*.js"))]
    n = len(records(run))
    assert len(list((run / "view_files" / "e").glob("*.js"))) == n == len(list((run / "view_files" / "c").glob("*.0.js")))
    for f in files:
        assert SECRET not in f.read_text(encoding="utf-8"), f
    html = page.read_text(encoding="utf-8")
    assert "http://" not in html.replace("http://www.w3.org/2000/svg", "") and "https://" not in html
    assert "</script>" not in html.split("window.IPV_DATA=", 1)[1].split(";</script>", 1)[0]


def test_cli_view_and_report_html(sweep: Path, tmp_path: Path) -> None:
    out = tmp_path / "v"
    proc = subprocess.run([sys.executable, "-m", "ip_runtime.cli.view", str(sweep), "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert Path(proc.stdout.strip()) == out / PAGE and (out / PAGE).is_file()
    rep = tmp_path / "r"
    proc = subprocess.run([sys.executable, "-m", "ip_runtime.cli.report", str(sweep), "--out", str(rep), "--html", "-q"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert (rep / PAGE).is_file() and (rep / "report.md").is_file()
    assert "viewer ->" in proc.stderr


@pytest.mark.parametrize("args", [["/no/such/dir"], []])
def test_cli_bad_input_is_one_line_exit_2(args: list[str], tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "ip_runtime.cli.view", *args], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) <= 3


def test_the_runner_writes_the_page_and_the_summary_names_it(tmp_path: Path) -> None:
    from ip_runtime.run.job import format_summary

    summary = make_run(tmp_path, count=1)
    assert summary.files["view"] == PAGE and (tmp_path / PAGE).is_file()
    assert f"viewer: {tmp_path / PAGE}" in format_summary(summary)


# --------------------------------------------------------------------------------------------- browser


class _Dom(HTMLParser):
    """Just enough of the dumped DOM: elements by id, by class, and their attributes."""

    def __init__(self) -> None:
        super().__init__()
        self.elements: list[tuple[str, dict[str, str]]] = []
        self.html = ""

    def feed(self, data: str) -> None:
        self.html += data
        super().feed(data)

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.elements.append((tag, {k: v or "" for k, v in attrs}))

    def by_id(self, ident: str) -> dict[str, str] | None:
        return next((a for _, a in self.elements if a.get("id") == ident), None)

    def by_class(self, name: str, tag: str | None = None) -> list[dict[str, str]]:
        return [a for t, a in self.elements if name in a.get("class", "").split() and (tag is None or t == tag)]

    def body(self) -> dict[str, str]:
        return next(a for t, a in self.elements if t == "body")


def dump(page: Path, hash_: str = "", budget_ms: int = 4000) -> _Dom:
    if CHROMIUM is None:
        pytest.skip("no chromium on PATH (scripts/setup.sh installs Debian's package as root)")
    url = page.resolve().as_uri() + (f"#{hash_}" if hash_ else "")
    proc = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                           "--no-first-run", "--user-data-dir=" + str(page.parent / ".chromium-profile"),
                           f"--virtual-time-budget={budget_ms}", "--dump-dom", url],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    dom = _Dom()
    dom.feed(proc.stdout)
    assert dom.body().get("data-ready") == "1", proc.stdout[:2000]
    return dom


@pytest.fixture(scope="module")
def page(sweep: Path) -> Path:
    return build_view([sweep])


def test_browser_overview_renders_the_tables_and_the_plot(page: Path) -> None:
    dom = dump(page)
    assert dom.body()["data-view"] == "overview"
    assert dom.by_class("t-table1", "table") and dom.by_class("t-table2", "table") and dom.by_class("t-cost", "table")
    assert dom.by_class("plot", "svg")
    assert dom.by_id("load-error") is None


def test_browser_episode_rows_equal_episodes_jsonl(page: Path, sweep: Path) -> None:
    recs = records(sweep)
    dom = dump(page, "episodes")
    rows = dom.by_class("ep-row", "tr")
    assert len(rows) == len(recs) == int(dom.by_id("ep-count")["data-count"])
    assert sorted(r["data-key"] for r in rows) == sorted(r["key"] for r in recs)
    assert int(dom.by_id("ep-solved")["data-count"]) == sum(r["success"] for r in recs)


@pytest.mark.parametrize("filt", ["method=no_validator", "success=false", "verdict=rejected", "n=3&method=inverse_prompt",
                                  "verdict=none", "domain=cooking"])
def test_browser_filters_select_the_right_episodes(page: Path, sweep: Path, filt: str) -> None:
    want = {}
    for kv in filt.split("&"):
        k, v = kv.split("=")
        want[k] = v
    verdict = {None: "none", True: "accepted", False: "rejected"}

    def keep(r: dict) -> bool:
        return all(verdict[r["validator_accepted"]] == v if k == "verdict" else str(r[k]).lower() == v
                   for k, v in want.items())

    expected = sorted(r["key"] for r in records(sweep) if keep(r))
    dom = dump(page, "episodes?" + filt)
    rows = dom.by_class("ep-row", "tr")
    assert sorted(r["data-key"] for r in rows) == expected
    assert int(dom.by_id("ep-count")["data-count"]) == len(expected)
    for name, value in want.items():  # the filter controls show the selection
        select = [a for t, a in dom.elements if t == "select" and a.get("id") == f"f-{name}"]
        assert select, name


def test_browser_an_episode_opens_with_its_attempts_and_steps(page: Path, sweep: Path) -> None:
    data = collect([sweep])
    ep = max(data.episodes, key=lambda e: (e.record.attempts, len(e.record.steps)))
    assert ep.record.attempts > 1
    dom = dump(page, f"episode/{ep.index}")
    assert dom.body()["data-view"] == "episode"
    assert dom.by_id("episode")["data-key"] == ep.key
    assert len(dom.by_class("attempt")) == ep.record.attempts
    cards = dom.by_class("step")
    assert len(cards) == len(ep.record.steps)
    bad = [s for s in ep.record.steps if s.verdict is True and not (s.applicable and s.claimed_state_correct)]
    assert len(dom.by_class("false-accept", "div")) == len(bad)
    assert dom.by_id("final-plan") is not None


def test_browser_translation_shows_missing_atoms(page: Path, sweep: Path) -> None:
    ep = next(e for e in collect([sweep]).episodes if e.record.translation_ok is False)
    dom = dump(page, f"episode/{ep.index}")
    counts = [int(a["data-count"]) for a in dom.by_class("n-missing")]
    assert sum(counts) >= 1


def test_browser_calls_of_an_episode_and_of_a_step(page: Path, sweep: Path) -> None:
    ep = next(e for e in collect([sweep]).episodes if e.record.steps)
    dom = dump(page, f"episode/{ep.index}/calls")
    assert int(dom.by_id("call-count")["data-count"]) == len(ep.calls) == len(dom.by_class("call", "details"))
    assert not dom.by_class("msg"), "requests and answers are built when a call is opened, not for the whole list"
    where = align_calls(ep.record.steps, ep.calls)
    want = sum(1 for w in where if w["step"] == 0)
    dom = dump(page, f"episode/{ep.index}/calls?step=0")
    assert int(dom.by_id("call-count")["data-count"]) == want >= 2  # the planner's call and the validator's
    dom = dump(page, f"episode/{ep.index}/call/1")
    opened = dom.by_id("call-1")
    assert opened is not None and "open" in opened
    assert len(dom.by_class("role-answer")) == 1  # the opened call's body, loaded from its file
    assert len(dom.by_class("msg")) == len(ep.calls[1]["messages"]) + 1 + bool(ep.calls[1].get("config"))


def test_browser_pages_show_every_matching_episode_once_in_sort_order(page: Path, sweep: Path) -> None:
    """With fewer rows a page than episodes, the pages together hold each episode once, sorted over all of
    them (not page by page), and a filter pages its own selection."""
    recs = records(sweep)
    calls = {r["key"]: r["lm_calls"] for r in recs}
    per = 4
    assert len(recs) > per
    pages = -(-len(recs) // per)
    keys: list[str] = []
    for k in range(pages):
        dom = dump(page, f"episodes?sort=calls&dir=desc&per={per}&page={k}")
        pager = dom.by_id("pager")
        assert (int(pager["data-pages"]), int(pager["data-page"])) == (pages, k)
        assert int(dom.by_id("ep-count")["data-count"]) == len(recs)
        rows = dom.by_class("ep-row", "tr")
        assert len(rows) == min(per, len(recs) - k * per)
        keys += [r["data-key"] for r in rows]
    assert sorted(keys) == sorted(calls)
    assert [calls[k] for k in keys] == sorted(calls.values(), reverse=True)
    ip = [r["key"] for r in recs if r["method"] == "inverse_prompt"]
    dom = dump(page, f"episodes?method=inverse_prompt&per={len(ip) - 1}&page=1")
    assert int(dom.by_id("ep-count")["data-count"]) == len(ip)
    assert [r["data-key"] for r in dom.by_class("ep-row", "tr")] == ip[-1:]  # index order, second page


def test_browser_a_call_opens_from_its_own_file(sweep: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Requests and answers are split into files of CALLS_CHUNK calls; opening a call loads its file only,
    and shows that call's answer (here with 4 calls a file, so an episode spans several)."""
    import html as html_lib

    import ip_runtime.view.page as view_page

    monkeypatch.setattr(view_page, "CALLS_CHUNK", 4)
    out = build_view([sweep], tmp_path / "v")
    ep = max(collect([sweep]).episodes, key=lambda e: len(e.calls))
    files = sorted((tmp_path / "v" / "view_files" / "c").glob(f"{ep.index}.*.js"))
    assert len(files) == -(-len(ep.calls) // 4) > 2
    last = len(ep.calls) - 1
    dom = dump(out, f"episode/{ep.index}/call/{last}")
    assert dom.by_id(f"call-{last}") is not None and dom.by_id("load-error") is None
    shown = re.findall(r'class="msg role-answer"><div class="role">answer</div><pre>(.*?)</pre>', dom.html, re.S)
    assert [html_lib.unescape(x) for x in shown] == [ep.calls[last]["response"]]
    loaded = re.findall(r'<script src="view_files/c/([\d.]+)\.js"', dom.html)
    assert loaded == [f"{ep.index}.{last // 4}"]


def test_browser_unknown_episode_is_a_message_not_a_blank_page(page: Path) -> None:
    dom = dump(page, "episode/99999")
    assert dom.by_id("load-error") is not None
