"""Methods of 2025-26 as config (issue 22): several proposals per step, search over them with the validator as
critic, votes on a validator step, critic panels and a memory of rejected attempts. Offline, with the scripted
oracle (tests/support/scripted.py) wrapped to make the mistakes each check needs; the exact call counts are asserted."""

from __future__ import annotations

import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

import dspy
import pytest
from support.configs import composed
from support.scripted import Oracle, scripted_lm

from ip_runtime.cli.run import CONF_DIR
from ip_runtime.core.errors import InputError
from ip_runtime.domains import load_domain
from ip_runtime.planning.generators import generate
from ip_runtime.planning.planner import optimal_plan
from ip_runtime.run.job import config_hash, settings_from
from ip_runtime.scoring import score_episode
from pipelines.config import NEW_DEFAULTS, MethodConfig, Schedule, load_method
from pipelines.memory import Memory
from pipelines.program import MethodProgram, ProgramSettings
from signatures import vocabulary

DOMAIN = load_domain("blocksworld")
# a problem whose start allows two actions (a detour beside the optimal first step)
PROBLEM = next(p for p in generate(DOMAIN, 3, 8, 0)
               if sum(a.applicable(p.task(DOMAIN).init) for a in p.task(DOMAIN).ground_actions) >= 2)
TASK = PROBLEM.task(DOMAIN)
VOCAB = vocabulary(DOMAIN, 3)
PLAN = optimal_plan(TASK)
IP = ["verify_state", "invert_action", "diff_states", "verdict", "check_goal"]
SHIPPED = ("tree_search", "intrinsic_critique", "llm_modulo", "self_consistency")


def settings(refinements: int = 0) -> ProgramSettings:
    return ProgramSettings(max_refinements=refinements, translate=True, translation_attempts=1, execute=False,
                           max_tokens=None)


def play(method: MethodConfig, answer, refinements: int = 0):
    program = MethodProgram(DOMAIN, VOCAB, method, Schedule(), settings(refinements), {})
    lm, eng = scripted_lm(answer)
    seeds: list[tuple[str, int | None, float | None]] = []
    complete = eng.complete

    def seen(request):
        from ip_runtime.lm import current_tags

        seeds.append((current_tags().get("step", "?"), request.config.seed, request.config.temperature))
        return complete(request)

    eng.complete = seen
    lm.kwargs["seed"] = 0
    with dspy.context(lm=lm, adapter=dspy.JSONAdapter()):
        res = program(PROBLEM.text, max_steps=12, problem_id=PROBLEM.problem_id, external_task=TASK)
    score = score_episode(TASK, res.plan, res.steps, res.prefixes, res.translation)
    return res, eng, score, seeds


def wrong_state(x: dict) -> list[str]:
    """A claimed state the validator must reject: the state before the step, unchanged."""
    return sorted(x["current_state"])


class FirstWrongAt:
    """The oracle, except that the first proposal asked for at step `index` claims a wrong state."""

    def __init__(self, index: int) -> None:
        self.oracle = Oracle(DOMAIN, {PROBLEM.text: TASK})
        self.index = index
        self.asked = 0

    def __call__(self, step: str, x: dict):
        out = self.oracle(step, x)
        if step in ("plan_next", "replan_next") and len(x["previous_actions"]) == self.index:
            self.asked += 1
            if self.asked == 1:
                return {**out, "next_state": wrong_state(x)}
        return out


# ------------------------------------------------------------------------------------------- proposals: k
def test_two_proposals_solve_where_one_fails_with_the_exact_calls():
    one, eng1, s1, _ = play(MethodConfig(name="k1", demos="none", steps=IP), FirstWrongAt(1))
    two, eng2, s2, seeds = play(MethodConfig(name="k2", demos="none", steps=IP, proposals=2), FirstWrongAt(1))
    assert not s1.success and one.validator_accepted is False
    assert s2.success and two.validator_accepted is True and two.attempts == 1
    n = len(PLAN)
    # translate; step 1: plan + 4 checks; step 2: plan + 4 checks, rejected
    assert len(eng1.calls) == 1 + 5 + 5
    # translate; every step: plan + 4 checks; step 2 twice (its first candidate rejected); the goal check
    assert len(eng2.calls) == 1 + 5 * n + 5 + 1
    step2 = [s for s in two.steps if s.index == 1]  # every judged candidate has its step record
    assert [(s.verdict, s.candidate["candidate"], s.candidate["chosen"]) for s in step2] == [
        (False, 1, False), (True, 2, True)]
    assert [s.candidate["calls"] for s in step2] == [5, 5] and [s.candidate["judge_calls"] for s in step2] == [4, 4]
    assert all(s.candidate["prompt_tokens"] > 0 and s.candidate["completion_tokens"] > 0 for s in step2)
    # first_accepted: step 1's first candidate was accepted, no second one sampled
    assert len([s for s in two.steps if s.index == 0]) == 1
    # sample 2 is another request: another seed (the LM's plus 1), at the proposal temperature
    plans = [(seed, t) for step, seed, t in seeds if step == "plan_next"]
    assert plans[1:3] == [(0, 0.7), (1, 0.7)]


def test_identical_candidates_are_judged_once_and_vote_picks_the_most_proposed():
    method = MethodConfig(name="kv", demos="none", steps=IP, proposals=3, select="vote")
    res, eng, score, _ = play(method, Oracle(DOMAIN, {PROBLEM.text: TASK}))
    assert score.success
    n = len(PLAN)
    # every step: 3 identical proposals, judged once (4 checks)
    assert len(eng.calls) == 1 + n * (3 + 4) + 1
    assert len(res.steps) == n  # one distinct candidate a step, one record
    assert res.steps[0].candidate["samples"] == [1, 2, 3] and res.steps[0].candidate["count"] == 3
    assert res.steps[0].candidate["calls"] == 3 + 4
    # first_accepted: two identical wrong samples at step 2, the second is not judged again
    always_wrong = FirstWrongAt(1)
    always_wrong.asked = -10**6  # every proposal at step 2 is the wrong one
    lazy = MethodConfig(name="kf", demos="none", steps=IP, proposals=2)
    res, eng, score, _ = play(lazy, lambda step, x: (
        {**always_wrong.oracle(step, x), "next_state": wrong_state(x)}
        if step == "plan_next" and len(x["previous_actions"]) == 1 else always_wrong.oracle(step, x)))
    assert not score.success and len(eng.calls) == 1 + 5 + (5 + 1)
    (rejected,) = [s for s in res.steps if s.index == 1]
    assert rejected.candidate["samples"] == [1, 2] and rejected.candidate["calls"] == 6


def test_self_consistency_submits_the_most_frequent_whole_plan():
    plans = iter([0, 1, 0, 1, 1])  # two samples are a wrong plan (the same one), three the oracle's

    oracle = Oracle(DOMAIN, {PROBLEM.text: TASK})

    def answer(step, x):
        out = oracle(step, x)
        if step == "plan_whole" and next(plans) == 0:
            return {"plan": out["plan"][:1]}
        return out

    res, eng, score, _ = play(load_method(CONF_DIR / "method" / "self_consistency.yaml"), answer)
    (entry,) = res.plan_candidates
    assert [c["count"] for c in entry["candidates"]] == [2, 3, 2, 3, 3] and entry["chosen"] == 2
    assert score.success and [s for s, _, _ in eng.calls].count("plan_whole") == 5 and len(eng.calls) == 6


# ------------------------------------------------------------------------------------------------ votes: n
@pytest.mark.parametrize("pattern, accepted", [
    ([True, False, True, False, True], True),
    ([False, True, False, True, True], True),
    ([True, False, False, True, False], False),
    ([True, False, True, False], False),  # a tie rejects
])
def test_a_scripted_vote_pattern_gives_the_exact_majority(pattern, accepted):
    oracle = Oracle(DOMAIN, {PROBLEM.text: TASK})
    votes = iter(pattern)

    def answer(step, x):
        out = oracle(step, x)
        if step == "verdict":
            return {"feasible": next(votes), "reason": "scripted"}
        return out

    method = MethodConfig(name="v", demos="none", steps=["verify_state", "invert_action", "diff_states",
                                                          {"verdict": {"votes": len(pattern)}}, "check_goal"])
    program = MethodProgram(DOMAIN, VOCAB, method, Schedule(), settings(), {})
    lm, eng = scripted_lm(answer)
    with dspy.context(lm=lm, adapter=dspy.JSONAdapter()):
        base = program.base_context(list(TASK.goal_list()), TASK)
        a = PLAN[0]
        verdict, fb, fields, _ = program.check_step(base, VOCAB, 0, TASK.init, a, a.apply(TASK.init), [], 0)
    assert verdict is accepted
    rec = fields["votes"]["verdict"]
    assert [v["answer"]["feasible"] for v in rec["votes"]] == pattern
    assert rec["tie"] is (pattern.count(True) == pattern.count(False)) and rec["result"] is accepted
    assert rec["temperature"] == 0.7 and [s for s, _, _ in eng.calls].count("verdict") == len(pattern)
    assert {t for s, _, t in eng.calls if s == "verdict"} == {0.7}


def test_votes_are_in_the_step_record_and_on_the_goal_check():
    method = MethodConfig(name="v", demos="none", steps=[{"verify_state": {"votes": 3}}, "invert_action",
                                                          "diff_states", "verdict", {"check_goal": {"votes": 3}}])
    res, eng, score, seeds = play(method, Oracle(DOMAIN, {PROBLEM.text: TASK}))
    assert score.success
    assert all(len(s.votes["verify_state"]["votes"]) == 3 for s in score.steps)
    assert res.goal_checks and len(res.goal_checks[-1]["votes"]["check_goal"]["votes"]) == 3
    assert [seed for step, seed, _ in seeds if step == "verify_state"][:3] == [0, 1, 2]


def test_a_sample_asks_for_another_seed_where_the_lm_or_its_engine_has_one():
    from pipelines.steps import sample_config

    lm, eng = scripted_lm(lambda step, x: {})
    with dspy.context(lm=lm):
        assert sample_config(2) == {"rollout_id": 2}  # no seed configured: none is added
        eng.seed = 5  # an engine seeding its calls itself, as the embedded model does
        assert sample_config(2) == {"rollout_id": 2, "seed": 7}
        lm.kwargs["seed"] = 1
        assert sample_config(2) == {"rollout_id": 2, "seed": 3}


def test_votes_on_a_computed_step_are_refused():
    with pytest.raises(ValueError, match="votes apply to model steps"):
        MethodConfig(name="bad", steps=[{"check_preconditions": {"votes": 3}}, "check_goal_rules"])


# ---------------------------------------------------------------------------------------------- critic panels
def test_a_critic_panel_combines_verdicts_and_records_each():
    oracle = Oracle(DOMAIN, {PROBLEM.text: TASK})
    bad = next(a for a in TASK.ground_actions if not a.applicable(TASK.init))

    def answer(step, x):
        if step == "plan_next" and not x["previous_actions"] and "feedback" not in x:
            return {"action": str(bad), "next_state": sorted(TASK.init)}
        if step == "standard_validate":  # a lenient self-critic: accepts every step
            return {"resulting_state": x["current_state"], "feasible": True, "reason": "looks fine"}
        return oracle(step, x)

    panel = {"self_critique": ["standard_validate"], "second": [{"standard_validate": {"as": "again"}}]}
    veto = MethodConfig(name="p", demos="none", steps=["check_preconditions", "check_goal_rules"], critics=panel)
    res, eng, score, _ = play(veto, answer, refinements=1)
    first = res.steps[0]
    assert first.verdict is False and first.critics["combine"] == "any_reject"
    assert [(c["critic"], c["verdict"]) for c in first.critics["verdicts"]] == [
        ("steps", False), ("self_critique", True), ("second", True)]
    assert first.feedback.startswith("[steps] ")
    replan = [x for s, x, _ in eng.calls if s == "replan_next"]
    assert replan and replan[0]["feedback"] == first.feedback  # the combined feedback is what the re-planner hears
    assert score.success
    majority = MethodConfig(name="p", demos="none", steps=["check_preconditions", "check_goal_rules"],
                            critics=panel, combine="majority")
    res, _, _, _ = play(majority, answer)
    assert res.steps[0].verdict is True  # two soft critics outvote the hard one


def test_a_critic_listing_a_goal_step_or_a_used_name_is_refused():
    with pytest.raises(ValueError, match="a critic lists validator steps"):
        MethodConfig(name="bad", steps=IP, critics={"c": ["check_goal"]})
    with pytest.raises(ValueError, match="listed elsewhere"):
        MethodConfig(name="bad", steps=IP, critics={"c": ["standard_validate"], "d": ["standard_validate"]})


# ------------------------------------------------------------------------------------------- memory: all
def test_memory_all_shows_every_rejected_attempt_within_its_budget():
    oracle = Oracle(DOMAIN, {PROBLEM.text: TASK})
    feedbacks: list[str] = []

    def answer(step, x):
        out = oracle(step, x)
        if step == "replan_next":
            feedbacks.append(x["feedback"])
        if step in ("plan_next", "replan_next") and not x["previous_actions"] and len(feedbacks) < 3:
            return {**out, "next_state": wrong_state(x)}  # attempts 1-3 are rejected at their first step
        return out

    method = MethodConfig(name="m", demos="none", steps=IP, memory="all")
    res, eng, score, _ = play(method, answer, refinements=3)
    assert score.success and res.attempts == 4
    assert [m["shown"] for m in res.memory] == [[1], [1, 2], [1, 2, 3]]
    last = feedbacks[-1]
    assert all(f"Attempt {k}:" in last for k in (1, 2, 3)) and "Do not repeat them" in last
    last_only = MethodConfig(name="m", demos="none", steps=IP)
    feedbacks.clear()
    res, _, _, _ = play(last_only, answer, refinements=3)
    assert not res.memory and "Attempt" not in feedbacks[-1]


def test_memory_keeps_the_latest_attempts_within_the_token_budget():
    mem = Memory("all", budget_tokens=60)
    for k in range(1, 6):
        mem.add(k, ["(pick-up b1)", "(stack b1 b2)"], f"Step 1 (pick-up b1) is wrong, attempt {k}.")
    text, shown = mem.feedback()
    assert shown["shown"] == [4, 5] and shown["left_out"] == 3 and "the 3 oldest are not repeated" in text
    assert shown["tokens"] <= 60 + 20  # the head line rides over the paragraphs' budget


# ----------------------------------------------------------------------------------------------- search
def test_a_dead_end_makes_dfs_backtrack_and_find_the_other_branch():
    oracle = Oracle(DOMAIN, {PROBLEM.text: TASK})
    detour = next(a for a in TASK.ground_actions if a.applicable(TASK.init) and a != PLAN[0])
    asked: dict[int, int] = {}

    def answer(step, x):
        out = oracle(step, x)
        if step != "plan_next":
            return out
        prev = x["previous_actions"]
        if not prev:  # the root: the detour first, the oracle's step second
            asked[0] = asked.get(0, 0) + 1
            if asked[0] == 1:
                return {"action": str(detour), "next_state": sorted(detour.apply(TASK.init))}
            return out
        if prev == [str(detour)]:  # below the detour every proposal claims a wrong state: a dead end
            return {**out, "next_state": wrong_state(x)}
        return out

    method = MethodConfig(name="dfs", demos="none", steps=IP, search="dfs", proposals=2)
    res, eng, score, _ = play(method, answer)
    assert score.success and res.validator_accepted is True
    (tree,) = res.search
    nodes = {n["id"]: n for n in tree["nodes"]}
    first, second = [n for n in tree["nodes"] if n["parent"] == 0]
    assert first["action"] == str(detour) and first["status"] == "dead_end"
    below = [n for n in tree["nodes"] if n["parent"] == first["id"]]
    assert below and all(n["status"] == "rejected" and n["verdict"] is False for n in below)
    assert second["action"] == str(PLAN[0])
    path = []
    node = nodes[tree["solution"]]
    while node["parent"] is not None:
        path.append(node["action"])
        node = nodes[node["parent"]]
    assert path[::-1] == [str(a) for a in PLAN] == res.plan
    kept = [s for s in res.steps if s.candidate["chosen"]]
    assert [s.action for s in kept] == res.plan  # the solution's branch; every other judged node has its record too
    assert {s.candidate["node"] for s in res.steps} == {n["id"] for n in tree["nodes"] if n["parent"] is not None
                                                        and n["action"] != "(done)"}
    # the root: 2 samples, each judged; below the detour: 2 identical wrong samples, judged once; then one
    # unique proposal per node (2 samples, judged once); the goal check
    n = len(PLAN)
    assert len(eng.calls) == 1 + (2 + 8) + (2 + 4) + (n - 1) * (2 + 4) + 1


def test_beam_keeps_width_nodes_and_records_the_pruned():
    oracle = Oracle(DOMAIN, {PROBLEM.text: TASK})
    detour = next(a for a in TASK.ground_actions if a.applicable(TASK.init) and a != PLAN[0])
    calls = {"root": 0}

    def answer(step, x):
        out = oracle(step, x)
        if step == "plan_next" and not x["previous_actions"]:
            calls["root"] += 1
            if calls["root"] == 1:  # proposed once; the oracle's step twice: the beam keeps the latter
                return {"action": str(detour), "next_state": sorted(detour.apply(TASK.init))}
        return out

    method = MethodConfig(name="beam", demos="none", steps=IP, search="beam", proposals=3, width=1)
    res, _, score, _ = play(method, answer)
    assert score.success
    kids = [n for n in res.search[0]["nodes"] if n["parent"] == 0]
    # in the order of the vote: the step proposed twice first
    assert [(n["action"], n["count"], n["status"]) for n in kids] == [
        (str(PLAN[0]), 2, "accepted"), (str(detour), 1, "pruned")]


def test_search_is_bounded_in_expansions():
    def answer(step, x):  # every proposal is rejected: the search never ends by itself
        out = Oracle(DOMAIN, {PROBLEM.text: TASK})(step, x)
        return {**out, "next_state": wrong_state(x)} if step == "plan_next" else out

    method = MethodConfig(name="dfs", demos="none", steps=IP, search="dfs", proposals=2, max_expansions=1)
    res, eng, score, _ = play(method, answer)
    assert not score.success and res.search[0]["expansions"] == 1 and res.search[0]["exhausted"]
    assert len(eng.calls) == 1 + 2 + 4  # translate, two identical proposals judged once


# ------------------------------------------------------------------------------------------- config, hash
def test_new_fields_at_their_defaults_leave_the_config_hash_alone():
    fields = MethodConfig.model_fields
    assert {k: fields[k].default for k in NEW_DEFAULTS} == NEW_DEFAULTS

    def h(*over: str) -> str:
        return config_hash(settings_from(composed(over)))

    base = h("method=inverse_prompt")
    assert base == h("method=inverse_prompt", "+method.memory=last", "+method.proposals=1")
    assert base != h("method=inverse_prompt", "+method.memory=all")
    assert len({h(f"method={m}") for m in SHIPPED} | {base}) == len(SHIPPED) + 1


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_methods_load_and_name_their_source(name):
    path = CONF_DIR / "method" / f"{name}.yaml"
    head = path.read_text().splitlines()[0]
    assert head.startswith("# ") and ("et al." in head or "beam" in head)
    method = settings_from(composed([f"method={name}"])).method
    assert method.name == name


def test_an_unknown_method_key_is_a_one_line_error(tmp_path):
    p = tmp_path / "m.yaml"
    p.write_text("steps: [verify_state, invert_action, diff_states, verdict]\nproposal: 3\n")
    with pytest.raises(InputError, match="proposal: unknown key"):
        load_method(p)
    p.write_text("steps: [verify_state, invert_action, diff_states, verdict]\nsearch: beam\nplan_mode: whole\n")
    with pytest.raises(InputError, match="needs plan_mode: stepwise"):
        load_method(p)


# ------------------------------------------------------------------------------- runs, records and the viewer
def _records(run_dir):
    from ip_runtime.records.episode import read_jsonl

    return list(read_jsonl(run_dir / "episodes.jsonl"))


def _run_shipped(tmp_path, name: str, domain: str = "blocksworld", count: int = 1):
    from support.scripted import oracle_factory

    from ip_runtime.run.job import run

    run_dir = tmp_path / f"{name}-{domain}"
    run(composed([f"method={name}", f"domain={domain}", f"count={count}", f"run_dir={run_dir}", "progress=false",
                  "max_refinements=1"]), lm_factory=oracle_factory(domain, n=3, count=count))
    return run_dir


def names_every_part(name: str, rec: dict) -> None:
    """The record of a shipped method names its candidates, votes and critic verdicts."""
    if name == "tree_search":
        (tree,) = rec["search"][-1:]
        assert tree["nodes"][0]["status"] == "root" and all("verdict" in n and "status" in n for n in tree["nodes"])
    elif name == "intrinsic_critique":
        assert all(len(s["votes"]["standard_validate"]["votes"]) == 5 for s in rec["steps"] if s["verdict"] is not None)
        assert rec["goal_checks"] and len(rec["goal_checks"][-1]["votes"]["check_goal"]["votes"]) == 5
    elif name == "llm_modulo":
        judged = [s for s in rec["steps"] if s["verdict"] is not None]
        assert judged and all([c["critic"] for c in s["critics"]["verdicts"]] == ["steps", "self_critique"]
                              for s in judged)
    elif name == "self_consistency":
        (entry,) = rec["plan_candidates"]
        assert len(entry["candidates"]) == 5 and entry["chosen"] == 1


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_methods_solve_with_a_correct_model_and_record_every_part(tmp_path, name):
    (rec,) = _records(_run_shipped(tmp_path, name))
    assert rec["success"] and rec["error"] is None and rec["method"] == name
    names_every_part(name, rec)


def test_browser_the_attempt_view_draws_the_search_tree(tmp_path):
    from test_view import dump

    from ip_runtime.view import build_view

    run_dir = _run_shipped(tmp_path, "tree_search")
    (rec,) = _records(run_dir)
    page = build_view([run_dir])
    dom = dump(page, "episode/0")
    assert len(dom.by_class("search-tree-box", "div")) == len(rec["search"])
    nodes = dom.by_class("node", "g")
    assert len(nodes) == sum(len(t["nodes"]) for t in rec["search"])
    statuses = [n["class"].split()[1] for n in nodes]
    assert statuses.count("goal") == 1 and statuses[0] == "root"
    assert len(dom.by_class("step-candidate", "div")) == len(rec["steps"])  # each judged node, its card
