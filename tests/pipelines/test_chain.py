"""`pipelines.chain`: a method's step chain over one context, with scripted step modules.

What is checked: `normalise` (lists of atoms as sorted sets, booleans kept); `majority` (the strictly most frequent
value, a tie for the top is a tie); `run_chain` over a list of `StepEntry`s: the steps run in order, each reads the
context under its bindings (optional inputs only when present) and writes its outputs under their plain and alias names;
a step that rejects stops the chain when a later step would write a verdict too (a screen), not otherwise; a step
failure propagates; and a step with ``votes: n``: asked n times as samples at the higher of the two temperatures, its
decision the majority, a tie rejecting, an unreadable vote abstaining, every vote kept in ``ctx.votes``. Through whole
scripted episodes, a vote pattern on a step of the validator chain gives the exact majority, and the votes are recorded
in the step record and on the goal check.

The model steps are scripted (`Script`): ``module(alias)`` gives a callable answering from a script and recording each
call, as `pipelines.steps.TypedStep` is called; one test goes through a real `TypedStep` and
`support.scripted.scripted_lm`. The computed steps are the registered ones.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import dspy
import pytest
from support.scripted import scripted_lm

from ip_runtime.lm import current_tags
from pipelines.chain import DECISIONS, majority, normalise, run_chain
from pipelines.config import StepEntry
from pipelines.contract import STEPS, Context, StepSpec
from pipelines.steps import StepFailure, TypedStep

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from support.branching_problem import DOMAIN, PLAN, PROBLEM, TASK, VOCAB, play, settings
from support.scripted import Oracle

from pipelines.config import MethodConfig, Schedule
from pipelines.program import MethodProgram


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


BEFORE = ["(clear a)", "(handempty)", "(ontable a)"]
AFTER = ["(holding a)"]


def step_ctx(**extra: Any) -> Context:
    """The base inputs of a validator step: picking up block a."""
    return Context({"current_state": list(BEFORE), "action": "(pick-up a)", "claimed_state": list(AFTER),
                    "previous_actions": [], "goal": ["(holding a)"], "domain": "pick-up: ...",
                    "inverses": "put-down undoes pick-up", **extra})


def goal_ctx(**extra: Any) -> Context:
    return Context({"goal": ["(on a b)"], "final_state": ["(on a b)", "(clear a)"], "actions": ["(stack a b)"],
                    "domain": "stack: ...", **extra})


@dataclass
class Call:
    alias: str
    inputs: dict[str, Any]
    temperature: float
    sample: int | None  # None: called without a sample (a step without votes)
    vote: Any  # the transcript tag `vote` the call ran under


@dataclass
class Script:
    """``module(alias)`` of `run_chain`: a step answering from ``answers[alias]`` (a dict every time, or a
    list by sample; an exception in it is raised) and recording each call in `calls`."""

    answers: dict[str, Any]
    calls: list[Call] = field(default_factory=list)

    def __call__(self, alias: str) -> Any:
        def step(*, vocab: Any, temperature: float, sample: int | None = None, **inputs: Any) -> Any:
            self.calls.append(Call(alias, inputs, temperature, sample, current_tags().get("vote")))
            answer = self.answers[alias]
            if isinstance(answer, list):
                answer = answer[sample or 0]
            if isinstance(answer, BaseException):
                raise answer
            return SimpleNamespace(**answer)

        return step

    def order(self) -> list[str]:
        return [c.alias for c in self.calls]


def unreadable(alias: str, why: str = "the answer could not be read (no JSON)") -> StepFailure:
    return StepFailure(alias, why)


# ------------------------------------------------------------------------------------- normalise, majority
def test_normalise_turns_a_list_of_atoms_into_a_sorted_set() -> None:
    assert normalise(["(b)", "(a)", "(b)"]) == ["(a)", "(b)"]
    assert normalise(("(z)", "(y)")) == ["(y)", "(z)"]
    assert normalise([]) == []


def test_normalise_keeps_booleans_and_other_values_as_they_are() -> None:
    assert normalise(True) is True
    assert normalise(False) is False
    assert normalise([3, 1, 3]) == [3, 1, 3]  # not atoms
    assert normalise(["(a)", 1]) == ["(a)", 1]
    assert normalise("(pick-up a)") == "(pick-up a)"
    assert normalise({"b": 1}) == {"b": 1}


def test_majority_is_the_strictly_most_frequent_value() -> None:
    assert majority([True, False, True]) == (True, False)
    assert majority([1, 1, 1, 2, 3]) == (1, False)  # a tie below the top does not matter
    assert majority(["only"]) == ("only", False)


def test_majority_compares_values_by_content() -> None:
    assert majority([{"a": 1, "b": 2}, {"b": 2, "a": 1}, {"a": 3}]) == ({"a": 1, "b": 2}, False)
    assert majority([["(x)"], ["(x)"], ["(y)"]]) == (["(x)"], False)


def test_majority_of_a_tie_for_the_top_or_of_nothing_is_a_tie() -> None:
    assert majority([True, False]) == (None, True)
    assert majority(["a", "a", "b", "b", "c"]) == (None, True)
    assert majority([]) == (None, True)


def test_decisions_are_voted_in_order_of_precedence() -> None:
    assert DECISIONS == ("feasible", "goal_reached", "state_correct")


# -------------------------------------------------------------------------------------------- run_chain
INVERSE_CHAIN = [StepEntry("verify_state", "verify_state"), StepEntry("invert_action", "invert_action"),
                 StepEntry("diff_states_computed", "diff_states_computed"),
                 StepEntry("verdict_computed", "verdict_computed")]


def test_run_chain_runs_the_steps_in_order_and_feeds_each_the_outputs_before_it() -> None:
    script = Script({"verify_state": {"resulting_state": AFTER, "state_correct": True},
                     "invert_action": {"inverse_action": "(put-down a)",
                                       "inverted_state": ["(ontable a)", "(clear a)", "(handempty)"]}})
    ctx = run_chain(INVERSE_CHAIN, step_ctx(), script, vocab=None, temperature=0.3)
    assert script.order() == ["verify_state", "invert_action"]
    assert script.calls[0].inputs == {"domain": "pick-up: ...", "current_state": BEFORE, "action": "(pick-up a)",
                                      "claimed_state": AFTER}
    assert script.calls[1].inputs == {"inverses": "put-down undoes pick-up", "action": "(pick-up a)",
                                      "resulting_state": AFTER}
    assert [c.temperature for c in script.calls] == [0.3, 0.3]
    assert [c.sample for c in script.calls] == [None, None]
    assert ctx.get("difference") == []
    assert (ctx.get("feasible"), ctx.get("reason")) == (True, "ok")


def test_run_chain_records_a_rejection_by_its_verdict_step() -> None:
    script = Script({"verify_state": {"resulting_state": AFTER, "state_correct": True},
                     "invert_action": {"inverse_action": "(put-down a)", "inverted_state": ["(clear a)"]}})
    ctx = run_chain(INVERSE_CHAIN, step_ctx(), script, vocab=None, temperature=0.0)
    assert ctx.get("difference") == ["(handempty)", "(ontable a)"]
    assert ctx.get("feasible") is False
    assert ctx.get("reason") == "undoing it does not restore the state before it"


def test_run_chain_writes_outputs_under_their_plain_and_alias_names_and_normalises_them() -> None:
    entries = [StepEntry("verify_state", "recheck")]
    script = Script({"recheck": {"resulting_state": ["(b)", "(a)", "(a)"], "state_correct": False}})
    ctx = run_chain(entries, step_ctx(), script, vocab=None, temperature=0.0)
    assert script.order() == ["recheck"]
    for name in ("resulting_state", "recheck.resulting_state"):
        assert ctx.get(name) == ["(a)", "(b)"]
    for name in ("state_correct", "recheck.state_correct"):
        assert ctx.get(name) is False
    assert "verify_state.state_correct" not in ctx


def test_run_chain_reads_a_bound_input_from_the_name_it_is_bound_to() -> None:
    entries = [StepEntry("invert_action", "invert_action", bindings=(("resulting_state", "claimed_state"),))]
    script = Script({"invert_action": {"inverse_action": "(put-down a)", "inverted_state": BEFORE}})
    run_chain(entries, step_ctx(resulting_state=["(not this one)"]), script, vocab=None, temperature=0.0)
    assert script.calls[0].inputs["resulting_state"] == AFTER


def test_run_chain_gives_an_optional_input_only_when_the_context_has_it() -> None:
    entries = [StepEntry("verdict_computed", "verdict_computed")]
    without = run_chain(entries, step_ctx(difference=[]), Script({}), vocab=None, temperature=0.0)
    assert (without.get("feasible"), without.get("reason")) == (True, "ok")
    wrong = run_chain(entries, step_ctx(difference=[], state_correct=False), Script({}), vocab=None, temperature=0.0)
    assert (wrong.get("feasible"), wrong.get("reason")) == (False, "the claimed state is wrong")


def test_run_chain_gives_an_optional_input_of_a_computed_step_only_when_present(
        monkeypatch: pytest.MonkeyPatch) -> None:
    probe = StepSpec("probe", "step", ("action",), ("feasible", "seen"),
                     fn=lambda x: {"feasible": True, "seen": sorted(x.items())}, optional=("note",))
    monkeypatch.setitem(STEPS, "probe", probe)
    entries = [StepEntry("probe", "probe", bindings=(("note", "remark"),))]
    absent = run_chain(entries, step_ctx(note="not bound to this"), Script({}), vocab=None, temperature=0.0)
    assert absent.get("seen") == [("action", "(pick-up a)")]
    present = run_chain(entries, step_ctx(remark=None), Script({}), vocab=None, temperature=0.0)
    assert present.get("seen") == [("action", "(pick-up a)"), ("note", None)]


def test_a_rejecting_screen_stops_the_chain_before_the_next_verdict_step() -> None:
    entries = [StepEntry("standard_validate", "standard_validate"), StepEntry("inverse_validate", "inverse_validate")]
    script = Script({"standard_validate": {"resulting_state": BEFORE, "feasible": False,
                                           "reason": "(holding a) is not a precondition"},
                     "inverse_validate": {"feasible": True}})
    ctx = run_chain(entries, step_ctx(), script, vocab=None, temperature=0.0)
    assert script.order() == ["standard_validate"]
    assert (ctx.get("feasible"), ctx.get("reason")) == (False, "(holding a) is not a precondition")
    assert "inverse_validate.feasible" not in ctx


def test_an_accepting_screen_lets_the_later_verdict_step_decide() -> None:
    entries = [StepEntry("standard_validate", "standard_validate"), StepEntry("inverse_validate", "inverse_validate")]
    inverse = {"resulting_state": AFTER, "state_correct": False, "inverse_action": "(put-down a)",
               "inverted_state": BEFORE, "difference": [], "feasible": False, "reason": "the claimed state is wrong"}
    script = Script({"standard_validate": {"resulting_state": AFTER, "feasible": True, "reason": "ok"},
                     "inverse_validate": inverse})
    ctx = run_chain(entries, step_ctx(), script, vocab=None, temperature=0.0)
    assert script.order() == ["standard_validate", "inverse_validate"]
    assert ctx.get("standard_validate.feasible") is True
    assert (ctx.get("feasible"), ctx.get("reason")) == (False, "the claimed state is wrong")


def test_a_rejection_by_the_last_verdict_step_does_not_stop_the_steps_after_it() -> None:
    entries = [StepEntry("standard_validate", "standard_validate"), StepEntry("verify_state", "verify_state")]
    script = Script({"standard_validate": {"resulting_state": BEFORE, "feasible": False, "reason": "no"},
                     "verify_state": {"resulting_state": AFTER, "state_correct": True}})
    ctx = run_chain(entries, step_ctx(), script, vocab=None, temperature=0.0)
    assert script.order() == ["standard_validate", "verify_state"]
    assert (ctx.get("feasible"), ctx.get("state_correct")) == (False, True)


def test_a_goal_chain_stops_at_a_goal_step_that_says_the_goal_is_not_reached() -> None:
    entries = [StepEntry("check_goal", "check_goal"), StepEntry("check_goal", "recheck")]
    script = Script({"check_goal": {"goal_reached": False, "reason": "(on a b) does not hold"},
                     "recheck": {"goal_reached": True, "reason": "ok"}})
    ctx = run_chain(entries, goal_ctx(), script, vocab=None, temperature=0.0)
    assert script.order() == ["check_goal"]
    assert script.calls[0].inputs == {"goal": ["(on a b)"], "final_state": ["(on a b)", "(clear a)"]}
    assert (ctx.get("goal_reached"), ctx.get("reason")) == (False, "(on a b) does not hold")
    script.answers["check_goal"] = {"goal_reached": True, "reason": "ok"}
    script.answers["recheck"] = {"goal_reached": False, "reason": "recheck says no"}
    again = run_chain(entries, goal_ctx(), script, vocab=None, temperature=0.0)
    assert script.order() == ["check_goal", "check_goal", "recheck"]
    assert (again.get("check_goal.goal_reached"), again.get("goal_reached")) == (True, False)


def test_a_step_failure_ends_the_chain_and_propagates() -> None:
    script = Script({"verify_state": unreadable("verify_state"), "invert_action": {}})
    ctx = step_ctx()
    with pytest.raises(StepFailure) as err:
        run_chain(INVERSE_CHAIN, ctx, script, vocab=None, temperature=0.0)
    assert (err.value.step, err.value.reason) == ("verify_state", "the answer could not be read (no JSON)")
    assert script.order() == ["verify_state"]
    assert "state_correct" not in ctx and "feasible" not in ctx


def test_a_step_without_votes_records_no_votes() -> None:
    script = Script({"verify_state": {"resulting_state": AFTER, "state_correct": True}})
    ctx = run_chain([StepEntry("verify_state", "verify_state", votes=1)], step_ctx(), script, vocab=None,
                    temperature=0.0, vote_temperature=0.9)
    assert ctx.votes == {}
    assert [(c.sample, c.temperature, c.vote) for c in script.calls] == [(None, 0.0, None)]


# ---------------------------------------------------------------------------------------------------- votes
def test_votes_on_a_step_decide_by_majority_and_record_every_vote() -> None:
    entries = [StepEntry("verify_state", "verify_state", votes=3)]
    script = Script({"verify_state": [{"resulting_state": ["(b)", "(a)"], "state_correct": False},
                                      {"resulting_state": ["(x)"], "state_correct": True},
                                      {"resulting_state": ["(y)"], "state_correct": True}]})
    ctx = run_chain(entries, step_ctx(), script, vocab=None, temperature=0.2, vote_temperature=0.7)
    assert ctx.get("state_correct") is True
    assert ctx.get("resulting_state") == ["(x)"]  # the first vote that gave the winning decision
    assert ctx.votes == {"verify_state": {
        "n": 3, "temperature": 0.7, "decides": "state_correct", "result": True, "tie": False,
        "counts": {"false": 1, "true": 2},
        "votes": [{"vote": 1, "answer": {"resulting_state": ["(a)", "(b)"], "state_correct": False}},
                  {"vote": 2, "answer": {"resulting_state": ["(x)"], "state_correct": True}},
                  {"vote": 3, "answer": {"resulting_state": ["(y)"], "state_correct": True}}]}}


def test_votes_are_samples_at_the_higher_of_the_two_temperatures_each_tagged_with_its_vote() -> None:
    entries = [StepEntry("check_goal", "check_goal", votes=3)]
    script = Script({"check_goal": {"goal_reached": True, "reason": "ok"}})
    run_chain(entries, goal_ctx(), script, vocab=None, temperature=0.2, vote_temperature=0.7)
    assert [(c.sample, c.temperature, c.vote) for c in script.calls] == [(0, 0.7, 1), (1, 0.7, 2), (2, 0.7, 3)]
    hotter = Script({"check_goal": {"goal_reached": True, "reason": "ok"}})
    ctx = run_chain(entries, goal_ctx(), hotter, vocab=None, temperature=0.9, vote_temperature=0.7)
    assert [c.temperature for c in hotter.calls] == [0.9, 0.9, 0.9]
    assert ctx.votes["check_goal"]["temperature"] == 0.9


def test_a_tie_of_votes_rejects_with_the_answer_of_the_first_rejecting_vote() -> None:
    entries = [StepEntry("standard_validate", "standard_validate", votes=4)]
    script = Script({"standard_validate": [{"resulting_state": AFTER, "feasible": True, "reason": "ok"},
                                           {"resulting_state": BEFORE, "feasible": False, "reason": "first no"},
                                           {"resulting_state": AFTER, "feasible": True, "reason": "ok"},
                                           {"resulting_state": BEFORE, "feasible": False, "reason": "second no"}]})
    ctx = run_chain(entries, step_ctx(), script, vocab=None, temperature=0.0, vote_temperature=0.7)
    assert (ctx.get("feasible"), ctx.get("reason"), ctx.get("resulting_state")) == (False, "first no", BEFORE)
    record = ctx.votes["standard_validate"]
    assert (record["tie"], record["result"], record["counts"]) == (True, False, {"true": 2, "false": 2})


def test_an_unreadable_vote_abstains() -> None:
    entries = [StepEntry("standard_validate", "standard_validate", votes=3)]
    yes = {"resulting_state": AFTER, "feasible": True, "reason": "ok"}
    no = {"resulting_state": BEFORE, "feasible": False, "reason": "no"}
    tied = run_chain(entries, step_ctx(), Script({"standard_validate": [unreadable("standard_validate"), yes, no]}),
                     vocab=None, temperature=0.0)
    assert tied.get("feasible") is False  # 1 against 1: a tie, which rejects
    assert tied.votes["standard_validate"]["votes"][0] == {"vote": 1,
                                                            "error": "the answer could not be read (no JSON)"}
    assert tied.votes["standard_validate"]["counts"] == {"true": 1, "false": 1}
    won = run_chain(entries, step_ctx(), Script({"standard_validate": [unreadable("standard_validate"), yes, yes]}),
                    vocab=None, temperature=0.0)
    assert (won.get("feasible"), won.votes["standard_validate"]["tie"]) == (True, False)


def test_votes_on_a_step_writing_several_decisions_decide_by_feasible_first() -> None:
    entries = [StepEntry("inverse_validate", "inverse_validate", votes=3)]
    base = {"resulting_state": AFTER, "inverse_action": "(put-down a)", "inverted_state": BEFORE, "difference": []}
    script = Script({"inverse_validate": [{**base, "state_correct": True, "feasible": False, "reason": "no 1"},
                                          {**base, "state_correct": True, "feasible": False, "reason": "no 2"},
                                          {**base, "state_correct": False, "feasible": True, "reason": "ok"}]})
    ctx = run_chain(entries, step_ctx(), script, vocab=None, temperature=0.0)
    assert ctx.votes["inverse_validate"]["decides"] == "feasible"
    assert (ctx.get("feasible"), ctx.get("reason")) == (False, "no 1")


def test_a_step_whose_every_vote_is_unreadable_fails() -> None:
    entries = [StepEntry("verify_state", "verify_state", votes=3)]
    script = Script({"verify_state": [unreadable("verify_state", f"bad answer {i}") for i in range(3)]})
    ctx = step_ctx()
    with pytest.raises(StepFailure) as err:
        run_chain(entries, ctx, script, vocab=None, temperature=0.0)
    assert err.value.step == "verify_state"
    assert err.value.reason == "none of its 3 votes could be read (bad answer 2)"
    assert [v["error"] for v in ctx.votes["verify_state"]["votes"]] == ["bad answer 0", "bad answer 1",
                                                                       "bad answer 2"]


def test_a_step_without_a_decision_votes_on_its_whole_answer() -> None:
    entries = [StepEntry("invert_action", "invert_action", votes=3)]
    script = Script({"invert_action": [
        {"inverse_action": "(stack a b)", "inverted_state": ["(c)"]},
        {"inverse_action": "(put-down a)", "inverted_state": ["(b)", "(a)"]},
        {"inverse_action": "(put-down a)", "inverted_state": ["(a)", "(b)", "(a)"]}]})
    ctx = run_chain(entries, step_ctx(resulting_state=AFTER), script, vocab=None, temperature=0.0)
    assert (ctx.get("inverse_action"), ctx.get("inverted_state")) == ("(put-down a)", ["(a)", "(b)"])
    record = ctx.votes["invert_action"]
    assert record["decides"] == "answer"
    assert record["result"] == {"inverse_action": "(put-down a)", "inverted_state": ["(a)", "(b)"]}


def test_a_tie_of_whole_answers_fails_the_step() -> None:
    entries = [StepEntry("invert_action", "invert_action", votes=2)]
    script = Script({"invert_action": [{"inverse_action": "(put-down a)", "inverted_state": BEFORE},
                                       {"inverse_action": "(stack a b)", "inverted_state": BEFORE}]})
    with pytest.raises(StepFailure) as err:
        run_chain(entries, step_ctx(resulting_state=AFTER), script, vocab=None, temperature=0.0)
    assert (err.value.step, err.value.reason) == ("invert_action", "its 2 votes tie")


def test_votes_reach_a_typed_step_as_samples_of_a_scripted_engine() -> None:
    """The same vote through the real step module, adapter and LM: three requests, at the vote temperature,
    the majority of their answers written."""
    verdicts = iter([False, True, True])

    def answer(step: str, inputs: dict[str, Any]) -> dict[str, Any]:
        return {"resulting_state": ["(holding a)"], "state_correct": next(verdicts)}

    lm, eng = scripted_lm(answer)
    modules = {"verify_state": TypedStep("verify_state")}
    with dspy.context(lm=lm, adapter=dspy.JSONAdapter()):
        ctx = run_chain([StepEntry("verify_state", "verify_state", votes=3)], step_ctx(), modules.__getitem__,
                        vocab=None, temperature=0.0, vote_temperature=0.7)
    assert [(step, temperature) for step, _, temperature in eng.calls] == [("verify_state", 0.7)] * 3
    assert eng.calls[0][1]["claimed_state"] == AFTER
    assert ctx.get("state_correct") is True
    assert ctx.votes["verify_state"]["counts"] == {"false": 1, "true": 2}
