"""Issue 18: long campaigns on real endpoints. Outages never count as failures, reruns heal them, a moved
server resumes, a dead endpoint stops the job.

The endpoint is a real HTTP server on 127.0.0.1 (`FlakyLLM` of tests/support/loopback.py), spoken to through the real
``lm=vllm`` stack (litellm, the wire, the retries); its answers are scripted (they parse, they are not meant
to plan well). Faults are scripted per request, and every request with a fault ends its episode
(``lm.num_retries=0``), so the number of episodes that did not run is exact. The tests decide by events:
the server holds requests until the test lets them through, and the test waits for held requests, never
for a time.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from netutil import NO_LOOPBACK, loopback_ok

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

from ip_runtime.lm.build import LMSettings  # noqa: E402
from ip_runtime.lm.errors import is_infrastructure  # noqa: E402
from ip_runtime.records.episode import INFRASTRUCTURE, EpisodeRecord, append_jsonl, read_episode_records, read_records  # noqa: E402
from ip_runtime.report.tables import build_report, load_record_set  # noqa: E402
from ip_runtime.run.job import (LM_HASHED, LM_NOT_HASHED, RUN_HASHED, RUN_NOT_HASHED, Breaker, RunConfig,  # noqa: E402
                               config_hash, run, settings_from)
from support.configs import composed  # noqa: E402
from support.loopback import FlakyLLM, refused_api_base  # noqa: E402
from support.scripted import scripted_lm  # noqa: E402

REPO = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(not loopback_ok(), reason=NO_LOOPBACK)

ENV = {**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True", "PYTHONPATH": str(REPO)}
ENV.pop("VLLM_API_KEY", None)
TIMEOUT_S = 8  # lm.timeout_s: a stalled request is given up after this; a healthy loopback answer takes ms (margin: a busy machine)
# one of each fault the issue names, two rate limits and server errors, and one answer that is no JSON
INFRA_FAULTS = ["429", "500", "stall", "reset", "truncate", "429", "500"]
SCRIPT = [*INFRA_FAULTS, "garbage"]


def overrides(api_base: str, run_dir: Path, count: int, workers: int, *extra: str) -> list[str]:
    return ["lm=vllm", f"lm.api_base={api_base}", "lm.model=hosted_vllm/loopback", "lm.num_retries=0",
            f"lm.timeout_s={TIMEOUT_S}", "method=no_validator", "translate=false", f"count={count}",
            f"workers={workers}", "cache=false", "progress=false", f"run_dir={run_dir}", *extra]


def lines(run_dir: Path) -> list[dict]:
    path = run_dir / "episodes.jsonl"
    return [json.loads(x) for x in path.read_text(encoding="utf-8").splitlines()] if path.exists() else []


def ip_run(args: list[str], **kw) -> subprocess.Popen:
    """The real `ip-run` entry point in a subprocess (`run_dir=` given as Hydra's run dir)."""
    args = [f"hydra.run.dir={a.split('=', 1)[1]}" if a.startswith("run_dir=") else a for a in args]
    return subprocess.Popen([sys.executable, "-m", "ip_runtime.cli.run", *args], env=ENV, cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


# ------------------------------------------------------------------------------------ (a) + (b) heal


def test_a_flaky_campaign_is_healed_by_a_rerun_against_a_healthy_server_at_another_port(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    count, infra = 10, len(INFRA_FAULTS)
    with FlakyLLM(script=list(SCRIPT), stall_s=120) as flaky:
        first = run(composed(overrides(flaky.api_base, run_dir, count, 4, "lm.breaker=0")))
        flaky_seen, flaky_port = flaky.requests, flaky.port
    recs = lines(run_dir)
    broken = [r for r in recs if r["error"] and r["error"].startswith(INFRASTRUCTURE)]
    assert len(recs) == count and len(broken) == infra, [r["error"] for r in recs]
    kinds = {r["error"][len(INFRASTRUCTURE):].split(":", 1)[0] for r in broken}
    assert {"LMRateLimitError", "LMTimeoutError", "LMServerError"} <= kinds, kinds
    assert first.done == count and first.infrastructure_errors == infra and first.retried == 0
    assert sum(r["lm_requests"] for r in recs) == flaky_seen  # a faulted request is counted once, like any

    # (b) the figures are over the episodes that ran; the not-run ones are named per cell and cost what they cost
    found = load_record_set([run_dir])
    rep = build_report(found.records)
    ran = [r for r in recs if r not in broken]
    (cell,) = [c for c in rep.success if c.scenario is not None]
    assert (cell.success.n, cell.success.k, cell.not_run) == (count - infra, sum(r["success"] for r in ran), infra)
    (cost,) = rep.cost
    assert (cost.episodes, cost.not_run, cost.lm_calls) == (count, infra, sum(r["lm_calls"] for r in recs))
    from ip_runtime.report.render import render_markdown

    md = render_markdown(rep, image=None)
    assert f"({count - infra}); {infra} episodes not run (infrastructure errors)" in md
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["rows"][0]["episodes"] == count - infra and summary["rows"][0]["not_run"] == infra

    # the same command against a healthy server at another port: the moved server resumes, the outages heal
    with FlakyLLM() as healthy:
        assert healthy.port != flaky_port
        healed = run(composed(overrides(healthy.api_base, run_dir, count, 4, "lm.breaker=0")))
        healthy_seen = healthy.requests
    assert (healed.done, healed.retried, healed.skipped, healed.infrastructure_errors) == (infra, infra, count - infra, 0)
    assert healed.superseded == infra
    from ip_runtime.run.job import format_summary

    printed = format_summary(healed)
    assert f"{infra} episode(s) run ({infra} retried after an infrastructure error), {count - infra} already done" in printed
    assert json.loads((run_dir / "summary.json").read_text())["retried"] == infra
    every = lines(run_dir)
    assert len(every) == count + infra  # nothing deleted: the superseded records stay
    assert sum(r["lm_requests"] for r in every) == flaky_seen + healthy_seen
    latest = read_episode_records([run_dir / "episodes.jsonl"])
    assert len(latest) == count and latest.superseded == infra and latest.not_run == 0
    assert len({r.key for r in latest}) == count
    assert sorted(r.retry for r in latest) == [0] * (count - infra) + [1] * infra
    calls = [json.loads(x) for x in (run_dir / "transcripts.jsonl").read_text(encoding="utf-8").splitlines()]
    retried = {r.key for r in latest if r.retry}
    assert {c["tags"]["episode"] for c in calls if c["tags"].get("retry") == 1} == retried  # a retry's calls say so
    rep = build_report(latest.records)
    (cell,) = [c for c in rep.success if c.scenario is not None]
    assert (cell.success.n, cell.not_run) == (count, 0)
    # a third run has nothing left to do
    again = run(composed(overrides(refused_api_base(), run_dir, count, 4)))
    assert (again.done, again.skipped) == (0, count) and len(lines(run_dir)) == count + infra


def test_retry_errors_false_keeps_the_records_as_they_are(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    with FlakyLLM(script=["500", "500"]) as flaky:
        run(composed(overrides(flaky.api_base, run_dir, 3, 1)))
    assert sum(1 for r in lines(run_dir) if r["error"]) == 2
    with FlakyLLM() as healthy:
        s = run(composed(overrides(healthy.api_base, run_dir, 3, 1, "retry_errors=false")))
        assert healthy.requests == 0
    assert (s.done, s.skipped, s.retried) == (0, 3, 0) and len(lines(run_dir)) == 3


def test_a_parse_failure_is_a_result_not_an_infrastructure_error(tmp_path: Path) -> None:
    """An answer that is no JSON is the model's: the episode ran (and failed), it is not retried."""
    run_dir = tmp_path / "run"
    with FlakyLLM(script=["garbage"] * 50) as srv:
        s = run(composed(overrides(srv.api_base, run_dir, 2, 1)))
    recs = lines(run_dir)
    assert s.infrastructure_errors == 0 and len(recs) == 2 and not any(r["success"] for r in recs)
    with FlakyLLM() as srv:
        again = run(composed(overrides(srv.api_base, run_dir, 2, 1)))
    assert (again.done, again.retried) == (0, 0)


def test_what_is_an_infrastructure_error() -> None:
    from dspy.utils.exceptions import AdapterParseError, LMInvalidRequestError, LMRateLimitError, LMTimeoutError

    from ip_runtime.lm.errors import LMConfigError, ReplayMissError
    from pipelines.steps import StepFailure

    def chained(outer: BaseException, inner: BaseException) -> BaseException:
        outer.__cause__ = inner
        return outer

    assert is_infrastructure(LMTimeoutError("slow"))
    assert is_infrastructure(LMRateLimitError("429"))
    assert is_infrastructure(ConnectionRefusedError("refused"))
    assert is_infrastructure(chained(RuntimeError("wrapped"), ConnectionResetError("reset")))
    assert not is_infrastructure(LMInvalidRequestError("400: bad request"))
    assert not is_infrastructure(ReplayMissError("not in the recording"))
    assert not is_infrastructure(LMConfigError("no key"))
    assert not is_infrastructure(StepFailure("plan_next", "the answer could not be read"))
    assert not is_infrastructure(ValueError("a bug"))
    assert not is_infrastructure(AdapterParseError.__new__(AdapterParseError))


# ------------------------------------------------------------------------- reports: exact counts


def _rec(pid: str, success: bool = False, error: str | None = None, retry: int = 0, calls: int = 4,
         accepted: bool | None = True) -> EpisodeRecord:
    return EpisodeRecord(domain="blocksworld", n=3, problem_id=pid, seed=0, method="inverse_prompt", model="m",
                         success=success, validator_accepted=accepted, attempts=2, plan=[], lm_calls=calls,
                         prompt_tokens=10 * calls, completion_tokens=calls, wall_s=1.0, error=error, retry=retry,
                         key=f"blocksworld/n3/{pid}/inverse_prompt/m/s0")


def test_reports_and_the_viewer_count_the_episodes_that_ran(tmp_path: Path) -> None:
    """p01 solved; p02 failed; p03 an outage then solved on retry; p04 and p05 outages (twice for p05);
    p06 a failure whose message only looks alarming (no infrastructure prefix)."""
    down = f"{INFRASTRUCTURE}LMTimeoutError: timed out"
    path = tmp_path / "run" / "episodes.jsonl"
    path.parent.mkdir()
    for r in [_rec("p01", True), _rec("p02"), _rec("p03", error=down, calls=3), _rec("p04", error=down, calls=1),
              _rec("p05", error=down, calls=2), _rec("p03", True, retry=1), _rec("p05", error=down, retry=1, calls=5),
              _rec("p06", error="episode error: TimeoutError in the planner", accepted=False)]:
        append_jsonl(path, r)
    found = load_record_set([tmp_path])
    assert [r.problem_id for r in found] == ["p01", "p02", "p03", "p04", "p05", "p06"]  # first-seen order
    assert (len(found), found.superseded, found.not_run, found.duplicates) == (6, 2, 2, 0)
    assert len(read_records(path)) == 8  # the file reader sees every line
    rep = build_report(found.records, superseded=found.superseded_records)
    assert (rep.superseded, rep.superseded_calls) == (2, 3 + 2)
    cell = {c.scenario: c for c in rep.success}
    assert cell[("blocksworld", 3)].success.k == 2 and cell[("blocksworld", 3)].success.n == 4  # p01, p03 of 4 ran
    assert cell[("blocksworld", 3)].not_run == 2 and cell[None].not_run == 2
    acc = {c.scenario: c for c in rep.accuracy}[("blocksworld", 3)]
    assert (acc.tp, acc.tn, acc.fp, acc.fn, acc.m, acc.not_run) == (2, 1, 1, 0, 4, 2)
    (attempts,) = [a for a in rep.attempts]
    assert attempts.episodes == 4
    (cost,) = rep.cost
    # the cost counts every episode's latest record: 4 + 4 + 4 + 1 + 5 + 4 calls
    assert (cost.episodes, cost.not_run, cost.solved, cost.errors, cost.lm_calls) == (6, 2, 2, 1, 22)
    from ip_runtime.report.render import render_markdown, write_csvs

    md = render_markdown(rep, image=None)
    assert "50% [15–85] (4); 2 episodes not run (infrastructure errors)" in md
    assert "4 ran; 2 episodes not run (infrastructure errors), left out of every rate" in md
    assert "2 earlier record(s) superseded by a rerun of their episode: kept in the files, in no figure; they " \
           "spent 5 LM calls and 55 tokens more than the cost table shows." in md
    write_csvs(rep, tmp_path)
    table1 = (tmp_path / "table1.csv").read_text().splitlines()
    assert table1[0].endswith(",not_run") and table1[1].split(",")[5:7] == ["2", "4"] and table1[1].endswith(",2")

    from ip_runtime.view import build_view, collect
    from ip_runtime.view.page import index_row

    data = collect([tmp_path / "run"])
    assert [e.record for e in data.episodes] == found.records and data.superseded == 2
    rows = [index_row(e, 0) for e in data.episodes]
    assert [r["not_run"] for r in rows] == [False, False, False, True, True, False]
    assert [r["retry"] for r in rows] == [0, 0, 1, 0, 1, 0]
    page = build_view([tmp_path / "run"])
    text = page.read_text(encoding="utf-8")
    assert '"superseded":2' in text and "2 episodes not run (infrastructure errors)" in text

    from test_view import dump  # headless Chromium renders the page from disk

    overview = dump(page)
    note = overview.by_id("not-run")
    assert note is not None and (note["data-count"], note["data-superseded"]) == ("2", "2")
    episodes = dump(page, "episodes")
    assert len(episodes.by_class("ep-row", "tr")) == 6 and len(episodes.by_class("notrun", "tr")) == 2
    assert {r["data-key"] for r in episodes.by_class("notrun", "tr")} == {found.records[3].key, found.records[4].key}


def test_the_viewer_shows_a_retried_episode_with_its_own_calls(tmp_path: Path) -> None:
    from ip_runtime.view import collect

    run_dir = tmp_path / "run"
    run_dir.mkdir()
    key = "blocksworld/n3/p01/inverse_prompt/m/s0"
    append_jsonl(run_dir / "episodes.jsonl", _rec("p01", error=f"{INFRASTRUCTURE}LMServerError: 500"))
    append_jsonl(run_dir / "episodes.jsonl", _rec("p01", True, retry=1))
    for tags in ({"episode": key, "step": "plan_next"}, {"episode": key, "step": "plan_next", "retry": 1},
                 {"episode": key, "step": "verify_state", "retry": 1}):
        append_jsonl(run_dir / "transcripts.jsonl", {"tags": tags, "response": "{}"})
    (ep,) = collect([run_dir]).episodes
    assert ep.record.retry == 1 and [c["tags"].get("retry") for c in ep.calls] == [1, 1]


def test_across_run_directories_a_record_that_ran_beats_one_that_did_not(tmp_path: Path) -> None:
    for name, rec in (("a", _rec("p01", error=f"{INFRASTRUCTURE}LMServerError: 500")), ("b", _rec("p01", True))):
        (tmp_path / name).mkdir()
        append_jsonl(tmp_path / name / "episodes.jsonl", rec)
    found = load_record_set([tmp_path])
    assert len(found) == 1 and found.records[0].success and found.duplicates == 1


# ------------------------------------------------------------------------------------ (c) the breaker


@pytest.mark.parametrize("workers", [2, 8])
def test_the_breaker_stops_a_job_on_an_endpoint_that_refuses_every_connection(tmp_path: Path, workers: int) -> None:
    run_dir = tmp_path / "run"
    breaker, count = 3, 12
    p = ip_run(overrides(refused_api_base(), run_dir, count, workers, f"lm.breaker={breaker}"))
    out, err = p.communicate(timeout=600)
    assert p.returncode == 3, err[-3000:]
    assert "Traceback" not in err
    errors = [x for x in err.splitlines() if x.startswith("ip-run: error:")]
    assert len(errors) == 1, err[-3000:]
    assert f"stopped: {breaker} consecutive episodes ended in infrastructure errors (lm.breaker={breaker})" in errors[0]
    assert "Connection refused" in errors[0] and f"{count - breaker} episode(s) not started" in errors[0]
    recs = lines(run_dir)  # fewer or more workers than lm.breaker: at most lm.breaker episodes run while no call has
    # been answered
    assert len(recs) == breaker and all(r["error"].startswith(INFRASTRUCTURE) for r in recs)
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["not_started"] == count - breaker and summary["stopped"] in errors[0]
    # the endpoint is back (at another address): the same command continues from there
    with FlakyLLM() as healthy:
        s = run(composed(overrides(healthy.api_base, run_dir, count, 8, f"lm.breaker={breaker}")))
    assert (s.done, s.retried, s.skipped, s.stopped) == (count, breaker, 0, None)
    latest = read_episode_records([run_dir / "episodes.jsonl"])
    assert len(latest) == count and latest.not_run == 0


def test_a_sweep_exits_3_for_a_job_the_breaker_stopped(tmp_path: Path, monkeypatch) -> None:
    from omegaconf import OmegaConf

    import ip_runtime.cli.run as cli_run

    monkeypatch.setattr(cli_run, "_broken_jobs", [])
    callback = cli_run.SweepOutcome()
    config = OmegaConf.create({"hydra": {"sweep": {"dir": str(tmp_path)}}})
    callback.on_multirun_start(config)
    for job, data in enumerate([{"done": 7, "infrastructure_errors": 5, "stopped": "stopped: 5 consecutive ..."},
                                {"done": 7, "infrastructure_errors": 5, "stopped": None}]):
        (tmp_path / str(job)).mkdir()
        (tmp_path / str(job) / "summary.json").write_text(json.dumps({**data, "run_dir": str(tmp_path / str(job))}))
    callback.on_multirun_end(config)
    assert cli_run._broken_jobs == [str(tmp_path / "0")]


def test_the_breaker_counts_in_completion_order_and_resets_on_an_episode_that_ran() -> None:
    b = Breaker(3)
    down = _rec("p01", error=f"{INFRASTRUCTURE}LMServerError: 500")
    assert b.room(8) == 3  # nothing known yet: at most lm.breaker at once
    b.record(down)
    b.record(down)
    assert (b.tripped, b.room(8)) == (False, 1)
    b.record(_rec("p02"))  # one that ran resets the count and restores the workers
    assert (b.streak, b.room(8)) == (0, 8)
    for _ in range(3):
        b.record(down)
    assert b.tripped and "LMServerError: 500" in b.message(4)
    off = Breaker(0)
    for _ in range(10):
        off.record(down)
    assert not off.tripped and off.room(8) == 8


def test_the_breaker_learns_the_endpoint_is_alive_from_the_first_answered_call() -> None:
    b = Breaker(5)
    assert b.room(8) == 5
    b.answered()  # a call got an answer: every worker may run, before any episode ended
    assert (b.healthy, b.room(8), b.tripped) == (True, 8, False)
    b.record(_rec("p01", error=f"{INFRASTRUCTURE}LMServerError: 500"))  # unknown again
    assert (b.healthy, b.room(8)) == (False, 4)


def test_every_worker_runs_after_the_first_answered_call(tmp_path: Path) -> None:
    """8 workers, lm.breaker=5: five episodes start; once one request is answered, the other three start
    (before any episode has ended), so a job of equal episodes does not run in two rounds."""
    import threading

    count, out = 8, {}
    args = [a for a in overrides("", tmp_path, count, 8) if not a.startswith(("lm.api_base=", "lm.timeout_s="))]
    with FlakyLLM() as srv:
        srv.hold()  # every request waits in the server until the test lets it through
        job = threading.Thread(target=lambda: out.update(
            s=run(composed([*args, f"lm.api_base={srv.api_base}", "lm.timeout_s=300"]))), daemon=True)
        job.start()
        try:
            assert srv.wait_held(5, arrived=5, timeout=120), "five episodes did not start"
            srv.allow(1)  # one answer; that episode's next request and three new episodes' first ones arrive
            assert srv.wait_held(8, arrived=9, timeout=60), \
                f"{srv.requests} requests: the other episodes waited for an episode to end"
        finally:
            srv.release()
            job.join(600)
    assert out["s"].done == count and out["s"].infrastructure_errors == 0


def test_the_breaker_in_process_with_one_worker(tmp_path: Path, monkeypatch) -> None:
    def down(step, inputs):
        raise ConnectionRefusedError("connection refused by 127.0.0.1:9")

    cfg = composed(["method=no_validator", "count=8", "translate=false", "cache=false", "progress=false",
                    f"run_dir={tmp_path}", "lm.breaker=2"])
    s = run(cfg, lm_factory=lambda writer: scripted_lm(down, writer)[0])
    assert (s.done, s.not_started, s.infrastructure_errors) == (2, 6, 2) and s.stopped
    assert len(lines(tmp_path)) == 2


# ----------------------------------------------------------------------- (d) kill -9 while healing


def test_kill_9_in_the_middle_of_a_rerun_that_heals_loses_and_duplicates_nothing(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    count, infra = 6, 4
    with FlakyLLM(script=["500"] * infra) as flaky:
        run(composed(overrides(flaky.api_base, run_dir, count, 2, "lm.breaker=0")))
    assert sum(1 for r in lines(run_dir) if r["error"]) == infra and len(lines(run_dir)) == count

    with FlakyLLM() as healthy:
        healthy.hold()
        p = ip_run(overrides(healthy.api_base, run_dir, count, 1, "lm.breaker=0"))
        try:
            # let requests through one at a time until a healed record is on disk and the next episode's
            # request is held: with one worker, while a request is held every earlier record is written
            assert healthy.wait_held(1, arrived=1), "the rerun never sent a request"
            n = 1
            while len(lines(run_dir)) == count:
                healthy.allow(1)
                n += 1
                assert healthy.wait_held(1, arrived=n), "the rerun did not send its next request"
            assert len(lines(run_dir)) == count + 1
            p.kill()  # SIGKILL in the middle of the next retried episode (its request is held)
            p.communicate(timeout=60)
        finally:
            if p.poll() is None:
                p.kill()
                p.communicate(timeout=60)
    assert p.returncode == -9
    mid = read_episode_records([run_dir / "episodes.jsonl"])
    assert len(mid) == count and mid.not_run == infra - 1 and mid.superseded == 1

    with FlakyLLM() as healthy:
        s = run(composed(overrides(healthy.api_base, run_dir, count, 2, "lm.breaker=0")))
    assert (s.done, s.retried) == (infra - 1, infra - 1)
    every = lines(run_dir)
    assert len(every) == count + infra  # each outage retried once: nothing lost, nothing twice
    ran = [r for r in every if not (r["error"] or "").startswith(INFRASTRUCTURE)]
    assert len(ran) == len({r["key"] for r in ran}) == count
    from ip_runtime.view import collect

    view = collect([run_dir])
    assert len(view.episodes) == len({e.key for e in view.episodes}) == count
    assert not any(e.record.not_run for e in view.episodes) and view.superseded == infra


# ------------------------------------------------------------------------------- (3) the config hash


def test_every_setting_is_classified_hashed_or_not() -> None:
    """A new key must be put in one of the sets (docs/experiments.md lists them)."""
    lm_fields = set(LMSettings.model_fields)
    assert LM_HASHED | LM_NOT_HASHED == lm_fields and not LM_HASHED & LM_NOT_HASHED
    run_fields = set(RunConfig.model_fields)
    assert RUN_HASHED | RUN_NOT_HASHED == run_fields and not RUN_HASHED & RUN_NOT_HASHED


@pytest.mark.parametrize("change", [
    "lm.api_base=http://10.1.2.3:9000/v1", "lm.api_key_env=OTHER_KEY", "lm.timeout_s=7", "lm.num_retries=9",
    "lm.retry_timeouts=true", "lm.breaker=0", "lm.cache=false", "workers=8", "progress=true", "cache=false",
    "cache_dir=/tmp/elsewhere", "retry_errors=false", "count=40", "lm.name=moved",
])
def test_how_a_result_is_reached_is_not_hashed(change: str) -> None:
    base = ["lm=vllm", "lm.api_base=http://127.0.0.1:8000/v1"]
    assert config_hash(settings_from(composed([*base, change]))) == config_hash(settings_from(composed(base)))


@pytest.mark.parametrize("change", [
    "lm.model=hosted_vllm/another", "lm.temperature=0.3", "lm.seed=1", "lm.max_tokens=99", "lm.structured=guided_json",
    "lm.repair=1", "method=self_correction", "domain=gripper", "seed=3", "n=4", "max_refinements=2",
    "schedule=gemini", "translate=false",
])
def test_what_can_change_a_result_is_hashed(change: str) -> None:
    base = ["lm=vllm", "lm.api_base=http://127.0.0.1:8000/v1"]
    assert config_hash(settings_from(composed([*base, change]))) != config_hash(settings_from(composed(base)))


def test_openai_behind_a_proxy_sends_another_schema_dialect() -> None:
    """api_base counts only through what it changes on the wire: OpenAI's own endpoint takes a strict subset."""
    h = lambda *x: config_hash(settings_from(composed(["lm=openai", *x])))  # noqa: E731
    assert h() != h("lm.api_base=http://127.0.0.1:8000/v1")
    assert h("lm.api_base=http://127.0.0.1:8000/v1") == h("lm.api_base=http://10.0.0.7:8001/v1")


def test_a_moved_server_resumes_and_another_model_is_refused(tmp_path: Path) -> None:
    from ip_runtime.core.errors import InputError

    with FlakyLLM() as srv:
        run(composed(overrides(srv.api_base, tmp_path, 1, 1)))
    with FlakyLLM() as moved:
        s = run(composed(overrides(moved.api_base, tmp_path, 2, 1)))
    assert (s.done, s.skipped) == (1, 1)
    with pytest.raises(InputError, match="another config"):
        run(composed(overrides(refused_api_base(), tmp_path, 2, 1, "lm.temperature=0.5")))
    with pytest.raises(InputError, match="another config"):
        run(composed([*overrides(refused_api_base(), tmp_path, 2, 1), "lm.model=hosted_vllm/other"]))


def test_a_directory_of_the_old_hash_resumes_with_its_old_settings(tmp_path: Path) -> None:
    """Records before hash version 2 carry the v1 hash; the same settings resume them."""
    from ip_runtime.domains import load_domain
    from ip_runtime.core.errors import InputError
    from ip_runtime.run.job import _config_hash_v1

    version = load_domain("blocksworld").spec.version
    with FlakyLLM() as srv:
        run(composed(overrides(srv.api_base, tmp_path, 1, 1)))
        (rec,) = lines(tmp_path)
        old = _config_hash_v1(settings_from(composed(overrides(srv.api_base, tmp_path, 1, 1))), version)
        assert old != rec["config_hash"]
        (tmp_path / "episodes.jsonl").write_text(json.dumps({**rec, "config_hash": old}) + "\n")
        s = run(composed(overrides(srv.api_base, tmp_path, 2, 1)))
    assert (s.done, s.skipped) == (1, 1)
    # the v1 hash held api_base: such a directory resumes at its old address only
    with pytest.raises(InputError, match="another config"):
        run(composed(overrides(refused_api_base(), tmp_path, 2, 1)))
