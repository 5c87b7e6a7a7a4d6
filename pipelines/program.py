"""One method as one DSPy program: translate, plan step by step, validate, re-plan with feedback, execute.

`MethodProgram` is a `dspy.Module` whose sub-modules are built once from the method config: the
translator, the planner, the re-planner, and one `TypedStep` per model step of the validator (named
``check_<alias>``). So `named_predictors()` lists every model step, `save()`/`load()` write and read the
whole program, `set_lm()` points all of it at one model, and DSPy's optimisers see every step.

The program decides only from what the model and the validator say and what the runtime observes. It never
receives the true problem: the task arrives as text (or, for the `translate: false` ablation, as the PDDL
task the model is given), and the per-step ground truth is written afterwards by `ip_runtime.scoring`.
A rule-based check that simulates the real problem (`external_state: truth`, as ISR-LLM's validator does)
is handed that task explicitly as `external_task`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import dspy

from ip_runtime.domains import Domain
from ip_runtime.core.errors import InputError
from ip_runtime.runtime.execution import executed_step
from ip_runtime.lm import UsageMeter, transcript_context
from ip_runtime.records.episode import ExecutedStep, StepRecord
from ip_runtime.runtime import Runtime
from ip_runtime.sim import logic
from ip_runtime.sim.model import GroundAction, ProblemModel, State, Task, canonical, diff_states
from pipelines.chain import run_chain
from pipelines import classical as _classical  # noqa: F401  (registers the classical_plan step)
from pipelines.config import MethodConfig, Schedule, StepEntry
from pipelines.contract import STEPS, Context
from pipelines.demos import Demos
from pipelines.memory import Memory
from pipelines.panel import combine
from pipelines.search import Node, run_search
from pipelines.steps import StepFailure, TypedStep
from signatures import DONE, Vocabulary

__all__ = ["ProgramSettings", "LoopResult", "MethodProgram", "describe_domain", "describe_vocabulary"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ProgramSettings:
    """The run settings a program reads (conf/config.yaml holds their defaults)."""

    max_refinements: int
    translate: bool
    translation_attempts: int
    execute: bool
    max_tokens: int | None  # per call; None: the LM's default
    planner: Any = None  # ip_runtime.planning.planner.PlannerConfig of plan_mode: classical (None: conf/config.yaml's)


@dataclass
class LoopResult:
    plan: list[str] = field(default_factory=list)
    attempts: int = 0
    steps: list[StepRecord] = field(default_factory=list)
    prefixes: list[list[str]] = field(default_factory=list)  # per step: the actions before it (for the scorer)
    validator_accepted: bool | None = None
    goal_check: bool | None = None
    translation: dict[str, Any] | None = None
    execution_replans: int = 0
    execution: list[ExecutedStep] = field(default_factory=list)  # every action sent to the runtime, in order
    error: str | None = None
    planner: dict[str, Any] | None = None  # plan_mode: classical: the planner's status, name, seconds, cost, message
    goal_checks: list[dict[str, Any]] = field(default_factory=list)  # goal checks with votes, per attempt
    plan_candidates: list[dict[str, Any]] = field(default_factory=list)  # proposals > 1: sampled plans; done picks
    search: list[dict[str, Any]] = field(default_factory=list)  # search: the tree of each attempt
    memory: list[dict[str, Any]] = field(default_factory=list)  # memory: all: what each re-plan was shown


@dataclass
class _Outcome:
    accepted: bool
    steps: list[tuple[GroundAction, State]]  # the steps the validator accepted, in order
    proposed: list[GroundAction]  # every action this attempt proposed (accepted ones, then a rejected one)
    feedback: str = ""


def describe_domain(domain: Domain) -> str:
    """The actions with preconditions and effects, one line each, for prompts: a conditional or universal
    effect as "for every ?x - t when <condition> holds before: adds ...; deletes ...", then one line per
    derived predicate. A STRIPS action's line is as it always was."""
    lines = []
    for s in domain.model.schemas.values():
        head = "(" + " ".join([s.name, *(v for v, _ in s.params)]) + ")"

        def lits(items, neg=False):
            return " ".join(f"(not ({p} {' '.join(t)}))" if neg else f"({' '.join((p, *t))})" for p, t in items)

        needs = " ".join(x for x in (lits(s.pre_pos), lits(s.pre_neg, neg=True)) if x)
        if not s.is_strips:  # (in)equalities and the formula beyond the literals; then each when/forall effect
            eq = [f"(= {a} {b})" if pos else f"(not (= {a} {b}))" for pos, a, b in s.eq]
            rest = [logic.render_lifted(s.pre_rest)] if s.pre_rest is not None else []
            needs = " ".join(x for x in (needs, *eq, *rest) if x)
        line = f"{head}: needs {needs or 'nothing'}; adds {lits(s.add) or 'nothing'}; deletes {lits(s.delete) or 'nothing'}"
        for e in s.effects:
            scope = f"for every {' '.join(f'{v} - {t}' for v, t in e.variables)}" if e.variables else ""
            when = f"when {logic.render_lifted(e.condition)} holds before" if e.condition is not None else ""
            line += (f"; {' '.join(x for x in (scope, when) if x)}: adds {lits(e.add) or 'nothing'}; "
                     f"deletes {lits(e.delete) or 'nothing'}")
        lines.append(line)
    for pred, (params, body) in getattr(domain.model, "derived", {}).items():  # recomputed after every action
        head = "(" + " ".join([pred, *(v for v, _ in params)]) + ")"
        lines.append(f"{head} is derived: after every action it holds exactly when {logic.render_lifted(body)}")
    return "\n".join(lines)


def describe_vocabulary(domain: Domain, vocab: Vocabulary) -> str:
    preds = " ".join("(" + " ".join([p, *(f"?{t}" for t in types)]) + ")" for p, types in domain.model.predicates.items())
    by_type: dict[str, list[str]] = {}
    for o, t in vocab.objects.items():
        by_type.setdefault(t, []).append(o)
    objs = "; ".join(f"{t}: {' '.join(sorted(os))}" for t, os in by_type.items())
    return f"Predicates: {preds}\nObjects: {objs}"


class MethodProgram(dspy.Module):
    """A method's whole reasoning program for one domain; ``program(task_text, ...)`` plays one episode.

    Args:
        domain: the domain (its PDDL model, inverse map and messages).
        vocab: the domain's vocabulary for the size the program plays (a call may pass another).
        method: the method config (its steps were checked when it loaded).
        schedule: temperatures per refinement.
        settings: run settings (`ProgramSettings`).
        demos: few-shot demos per step name.
    """

    def __init__(self, domain: Domain, vocab: Vocabulary, method: MethodConfig, schedule: Schedule,
                 settings: ProgramSettings, demos: Demos) -> None:
        super().__init__()
        self.domain = domain
        self.vocab = vocab
        self.method = method
        self.schedule = schedule
        self.settings = settings
        self.domain_text = describe_domain(domain)
        self.inverses = "\n".join(domain.inverse_descriptions())
        mt = settings.max_tokens
        prog = method.programs.get
        self.translator = TypedStep("translate", demos.get("translate"), mt, prog("translate"))
        if method.plan_mode == "classical":  # LLM+P: the classical planner plans; no model planning step
            self.planner = self.replanner = None
        else:
            plan, replan = ("plan_next", "replan_next") if method.plan_mode == "stepwise" else ("plan_whole", "replan_whole")
            self.planner = TypedStep(plan, demos.get(plan), mt, prog(plan))
            self.replanner = TypedStep(replan, demos.get(replan) or demos.get(plan), mt, prog(replan))
        for e in method.model_entries:
            if e.spec.signature is not None and not hasattr(self, self._attr(e.alias)):
                setattr(self, self._attr(e.alias),
                        TypedStep(e.step, demos.get(e.step), mt, method.program_for(e.alias, e.step), alias=e.alias))

    @staticmethod
    def _attr(alias: str) -> str:
        return f"check_{alias}"

    def step_module(self, alias: str) -> TypedStep:
        return getattr(self, self._attr(alias))

    def model_steps(self) -> list[str]:
        """The aliases of the method's model steps, in order, after translate, plan and replan."""
        planning = [] if self.planner is None else [self.planner.step, self.replanner.step]
        return ["translate", *planning] + list(dict.fromkeys(
            e.alias for e in self.method.model_entries if e.spec.signature is not None))

    # ------------------------------------------------------------------------------------ translate
    def _translate(self, text: str, vocab: Vocabulary, problem_id: str, given: Task | None,
                   res: LoopResult) -> Task | None:
        if not self.settings.translate:
            if given is None:
                raise InputError("translate=false needs the problem's PDDL task (given_task)")
            return given
        feedback = ""
        vocab_text = describe_vocabulary(self.domain, vocab)
        for k in range(self.settings.translation_attempts):
            try:
                p = self.translator(vocab=vocab, temperature=self.schedule.translation.at(k), task=text,
                                    domain=vocab_text, feedback=feedback)
                task = self._belief_task(list(p.init), list(p.goal), vocab, problem_id)
            except (StepFailure, InputError) as exc:
                reason = exc.reason if isinstance(exc, StepFailure) else str(exc)
                feedback = f"Translation {k + 1} was rejected: {reason}"
                log.debug("translation attempt %d failed: %s", k + 1, reason)
                res.error = f"translation failed after {k + 1} attempt(s): {reason}"
                continue
            res.error = None
            res.translation = {"init": sorted(task.init), "goal": sorted(task.problem.goal_pos)
                               + [f"(not {a})" for a in sorted(task.problem.goal_neg)], "attempts": k + 1}
            return task
        return None

    def _belief_task(self, init: list[str], goal: list[str], vocab: Vocabulary, problem_id: str) -> Task:
        init_atoms = list(dict.fromkeys(canonical(a) for a in init))
        pos, neg = [], []
        for g in dict.fromkeys(str(x).strip() for x in goal):
            low = g.lower()
            if low.startswith("(not ") or low.startswith("(not("):
                neg.append(canonical(low[low.index("(", 1):-1]))
            else:
                pos.append(canonical(g))
        if not pos and not neg:
            raise InputError("the goal is empty")
        if not init_atoms:
            raise InputError("the initial state is empty")
        objects = None
        if not self.domain.spec.objects:  # a domain whose objects come from its problem files: the vocabulary's
            constants = self.domain.model.constants
            objects = {o: t for o, t in vocab.objects.items() if o not in constants}
        pddl = self.domain.problem_pddl(f"{problem_id}-translated", self._size(vocab), init_atoms, pos, neg,
                                        objects=objects)
        return self.domain.task(ProblemModel.parse(pddl, source="translation"))

    def _size(self, vocab: Vocabulary) -> int:
        """The problem size n of a vocabulary: its objects of the domain's sized type."""
        constants = self.domain.model.constants
        for typ, o in self.domain.spec.objects.items():
            if o.count == "n":
                return sum(1 for obj, t in vocab.objects.items() if t == typ and obj not in constants)
        return 0

    # ----------------------------------------------------------------------------------------- run
    def forward(self, task_text: str, *, max_steps: int, problem_id: str = "problem", vocab: Vocabulary | None = None,
                given_task: Task | None = None, external_task: Task | None = None,
                runtime: Runtime | None = None) -> LoopResult:
        """Play one episode.

        Args:
            task_text: the task in natural language (what the model is given).
            max_steps: actions per plan (bounds a looping model).
            problem_id: names the translated problem.
            vocab: the vocabulary of this problem (default: the program's).
            given_task: the PDDL task, used instead of a translation when `translate` is off.
            external_task: the task a rule-based check simulates (`external_state: truth`); default: the
                model's own translation.
            runtime: the world plans execute on, already reset to the problem (when `execute` is on).
        """
        vocab = vocab or self.vocab
        res = LoopResult()
        belief = self._translate(task_text, vocab, problem_id, given_task, res)
        if belief is None:
            return res
        goal = belief.goal_list()
        external = external_task if (external_task is not None and self.method.external_state == "truth") else belief
        base_ctx = self.base_context(goal, external)
        execute = self.settings.execute and runtime is not None
        max_attempts = 1 if not self.method.has_validator else 1 + self.settings.max_refinements
        executed: list[GroundAction] = []
        observed: State = belief.init
        prefix: list[tuple[GroundAction, State]] = []
        feedback = ""
        memory = Memory(self.method.memory, self.method.memory_tokens)  # pipelines.memory: what a re-plan is told
        plan: list[GroundAction] = []
        while res.attempts < max_attempts:
            refinement = res.attempts
            res.attempts += 1
            start = prefix[-1][1] if prefix else observed
            base = executed + [a for a, _ in prefix]
            with transcript_context(attempt=res.attempts):  # every call of the pass names it (the viewer's tie)
                out = self._attempt(res, belief, vocab, base_ctx, start, base, feedback, refinement, max_steps)
            plan = base + out.proposed
            if not out.accepted:
                res.validator_accepted = False if self.method.has_validator else None
                memory.add(res.attempts, out.proposed, out.feedback)
                feedback = self._remember(res, memory)
                prefix = prefix + out.steps if self.method.replan_from == "prefix" else []
                continue
            res.validator_accepted = True if self.method.has_validator else None
            if not execute:
                break
            to_run = prefix + out.steps
            prefix = []
            discrepancy = ""
            for k, (action, claimed) in enumerate(to_run):
                obs = runtime.execute(action)
                res.execution.append(executed_step(res.attempts, len(executed), action, claimed, obs))
                if obs.executed and not obs.fault:
                    executed.append(action)
                if not obs.executed or obs.fault or obs.state != claimed:
                    discrepancy = self._execution_feedback(action, claimed, obs)
                    res.execution[-1].feedback = discrepancy
                    observed = obs.state
                    plan = executed + [a for a, _ in to_run[k + 1:]]
                    break
            if not discrepancy:
                plan = list(executed)
                break
            res.execution_replans += 1
            if not self.method.replan_on_execution or res.attempts >= max_attempts:
                break
            res.execution[-1].replan = res.attempts + 1
            memory.add(res.attempts, [a for a, _ in to_run], discrepancy)
            feedback = self._remember(res, memory)
        res.plan = [str(a) for a in plan]
        return res

    @staticmethod
    def _remember(res: LoopResult, memory: Memory) -> str:
        """The next re-plan's feedback; with memory: all, what it shows is recorded (before attempt k+1)."""
        text, shown = memory.feedback()
        if shown is not None:
            res.memory.append({"before_attempt": res.attempts + 1, **shown})
        return text

    @staticmethod
    def _execution_feedback(action: GroundAction, claimed: State, obs: Any) -> str:
        if not obs.executed:
            return f"Executing {action} failed: its preconditions do not hold in the observed state."
        missing, extra = diff_states(claimed, obs.state)
        text = f"After executing {action} the observed state differs from the planned one"
        if obs.fault:
            text += f" ({obs.fault})"
        parts = []
        if missing:
            parts.append("planned but not observed: " + " ".join(missing))
        if extra:
            parts.append("observed but not planned: " + " ".join(extra))
        return text + (": " + "; ".join(parts) if parts else "") + ". Plan again from the observed state."

    # ------------------------------------------------------------------------------------- attempt
    def _attempt(self, res: LoopResult, belief: Task, vocab: Vocabulary, base_ctx: dict[str, Any], start: State,
                 base: list[GroundAction], feedback: str, refinement: int, max_steps: int) -> _Outcome:
        if self.method.plan_mode == "classical":
            return self._classical(res, belief, start, base, max_steps)
        temperature = self.schedule.planning.at(refinement)
        planner = self.replanner if feedback else self.planner
        extra = {"feedback": feedback} if feedback else {}
        if self.method.search != "none":
            return self._search(res, belief, vocab, base_ctx, start, base, planner, extra, refinement, max_steps)
        whole: list[Any] | None = None
        if self.method.plan_mode == "whole":
            if self.method.proposals > 1:
                return self._whole_proposals(res, belief, vocab, base_ctx, start, base, planner, extra, refinement,
                                             max_steps)
            try:
                p = planner(vocab=vocab, temperature=temperature, domain=self.domain_text, goal=base_ctx["goal"],
                            current_state=sorted(start), previous_actions=[str(a) for a in base], **extra)
                whole = list(p.plan)
            except StepFailure as exc:
                self._record_failure(res, len(base), exc.reason, list(base))
                return _Outcome(False, [], [], f"The plan could not be read: {exc.reason}.")
        return self._run_steps(res, belief, vocab, base_ctx, start, base, planner, extra, refinement, max_steps, whole)

    def _run_steps(self, res: LoopResult, belief: Task, vocab: Vocabulary, base_ctx: dict[str, Any], start: State,
                   base: list[GroundAction], planner: TypedStep, extra: dict[str, Any], refinement: int,
                   max_steps: int, whole: list[Any] | None) -> _Outcome:
        """One pass: the steps of `whole` (a whole plan), or the planner's next steps, each judged in turn;
        then the goal check."""
        temperature = self.schedule.planning.at(refinement)
        accepted: list[tuple[GroundAction, State]] = []
        actions = list(base)
        state = start
        for index in range(len(base), max_steps):
            if whole is not None:
                if index - len(base) >= len(whole):
                    break
                item = whole[index - len(base)]
                action_text, claimed_atoms = str(item.action), list(item.state)
            elif self.method.proposals > 1:  # k candidates, the chosen one is this step (or none is accepted)
                pick = self._propose_step(res, belief, vocab, base_ctx, planner, extra, state, actions, index,
                                          refinement)
                kind, value = pick
                if kind == "done":
                    break  # the chosen candidate says the plan is done
                if kind == "reject":
                    fb, rejected = value
                    return _Outcome(False, accepted, [a for a, _ in accepted] + rejected, fb)
                ga, claimed = value
                accepted.append((ga, claimed))
                actions.append(ga)
                state = claimed
                if belief.is_goal(state):
                    break
                continue
            else:
                try:
                    with transcript_context(step_index=index):
                        p = planner(vocab=vocab, temperature=temperature, domain=self.domain_text,
                                    goal=base_ctx["goal"], current_state=sorted(state),
                                    previous_actions=[str(a) for a in actions], **extra)
                except StepFailure as exc:
                    self._record_failure(res, index, exc.reason, actions)
                    return _Outcome(False, accepted, [a for a, _ in accepted],
                                    f"Step {index + 1}: the planner's answer could not be read: {exc.reason}.")
                action_text, claimed_atoms = str(p.action), list(p.next_state)
            if action_text.strip().lower() == DONE:
                break
            try:
                ga = belief.parse_action(action_text, where=f"step {index + 1}")
                claimed = frozenset(belief.check_atom(a, where=f"step {index + 1} state") for a in claimed_atoms)
            except InputError as exc:
                self._record_failure(res, index, str(exc), actions, action_text)
                return _Outcome(False, accepted, [a for a, _ in accepted], f"Step {index + 1} is not valid: {exc}.")
            with transcript_context(step_index=index):
                verdict, fb, fields, parse_error = self._check_step(base_ctx, vocab, index, state, ga, claimed,
                                                                    actions, refinement)
            res.steps.append(_step_record(res.attempts, index, ga, claimed, verdict, fb, fields, parse_error))
            res.prefixes.append([str(a) for a in actions])
            if verdict is False:
                return _Outcome(False, accepted, [a for a, _ in accepted] + [ga], fb)
            accepted.append((ga, claimed))
            actions.append(ga)
            state = claimed
            if belief.is_goal(state):  # the planner's own claimed state reaches the (translated) goal
                break
        gv, gfb = self._record_goal(res, base_ctx, vocab, state, actions, refinement)
        res.goal_check = gv
        if gv is False:
            return _Outcome(False, accepted, [a for a, _ in accepted], gfb)
        return _Outcome(True, accepted, [a for a, _ in accepted])

    def _record_goal(self, res: LoopResult, base_ctx: dict[str, Any], vocab: Vocabulary, state: State,
                     actions: list[GroundAction], refinement: int) -> tuple[bool | None, str]:
        """The goal chain; its votes (a goal step with votes > 1) go into ``res.goal_checks``."""
        gv, gfb, votes = self._goal_chain(base_ctx, vocab, state, actions, refinement)
        if votes:
            res.goal_checks.append({"attempt": res.attempts, "verdict": gv, "feedback": gfb, "votes": votes})
        return gv, gfb

    # ---------------------------------------------------------------------------- proposals and search
    def _candidates(self, res: LoopResult, belief: Task, vocab: Vocabulary, base_ctx: dict[str, Any],
                    planner: TypedStep, extra: dict[str, Any], state: State, actions: list[GroundAction], index: int,
                    refinement: int, lazy: bool) -> list[dict[str, Any]]:
        """The method's `proposals` candidates for step `index`, each judged by the validator once: sample i
        at ``max(schedule, proposal_temperature)`` with its own rollout and seed; a candidate equal to an
        earlier one (same action and claimed state) takes that one's verdict unjudged (``duplicate_of``).
        `lazy`: stop at the first accepted candidate. Each candidate counts the calls and tokens it took."""
        t = max(self.schedule.planning.at(refinement), self.method.proposal_temperature)
        out: list[dict[str, Any]] = []
        first: dict[Any, dict[str, Any]] = {}
        for i in range(self.method.proposals):
            cand: dict[str, Any] = {"candidate": i + 1}
            with UsageMeter() as usage, transcript_context(step_index=index, candidate=i + 1):
                key = None
                try:
                    p = planner(vocab=vocab, temperature=t, sample=i, domain=self.domain_text, goal=base_ctx["goal"],
                                current_state=sorted(state), previous_actions=[str(a) for a in actions], **extra)
                    text, atoms = str(p.action), list(p.next_state)
                except StepFailure as exc:
                    cand.update(action="", verdict=False, error=exc.reason,
                                feedback=f"Step {index + 1}: the planner's answer could not be read: {exc.reason}.")
                else:
                    cand["action"] = text
                    if text.strip().lower() == DONE:
                        cand.update(done=True, verdict=None)
                        key = DONE
                    else:
                        try:
                            ga = belief.parse_action(text, where=f"step {index + 1}")
                            claimed = frozenset(belief.check_atom(a, where=f"step {index + 1} state") for a in atoms)
                        except InputError as exc:
                            cand.update(verdict=False, error=str(exc), feedback=f"Step {index + 1} is not valid: {exc}.")
                        else:
                            key = (str(ga), tuple(sorted(claimed)))
                            cand.update(action=str(ga), claimed_state=sorted(claimed), _ga=ga, _claimed=claimed)
                if key is not None and key in first:
                    src = first[key]
                    cand.update({k: v for k, v in src.items() if k in ("verdict", "feedback", "reason", "done",
                                                                        "_fields", "_perr")})
                    cand["duplicate_of"] = src["candidate"]
                elif key is not None:
                    first[key] = cand
                    if key != DONE:
                        verdict, fb, fields, perr = self._check_step(base_ctx, vocab, index, state, cand["_ga"],
                                                                     cand["_claimed"], actions, refinement)
                        cand.update(verdict=verdict, feedback=fb, reason=fields.get("reason"), _fields=fields,
                                    _perr=perr)
            cand["key"] = key
            cand.update(calls=usage.lm_calls, prompt_tokens=usage.prompt_tokens,
                        completion_tokens=usage.completion_tokens)
            out.append(cand)
            if lazy and _accepted(cand):
                break
        return out

    def _propose_step(self, res: LoopResult, belief: Task, vocab: Vocabulary, base_ctx: dict[str, Any],
                      planner: TypedStep, extra: dict[str, Any], state: State, actions: list[GroundAction],
                      index: int, refinement: int) -> tuple[str, Any]:
        """Step `index` from k candidates (`select`): ("step", (action, claimed state)) of the chosen one,
        ("done", None) when the chosen candidate says the plan is done, or ("reject", (feedback, [the rejected
        action])) when none is accepted. The step record is the chosen candidate's (or the first rejected
        one's) and lists every candidate."""
        cands = self._candidates(res, belief, vocab, base_ctx, planner, extra, state, actions, index, refinement,
                                 lazy=self.method.select == "first_accepted")
        listed = [_public(c) for c in cands]
        ok = [c for c in cands if _accepted(c)]
        if ok:
            if self.method.select == "vote":  # the accepted candidate proposed most often; a tie: the first
                counts: dict[Any, int] = {}
                for c in ok:
                    counts[c["key"]] = counts.get(c["key"], 0) + 1
                chosen = max(ok, key=lambda c: (counts[c["key"]], -c["candidate"]))
            else:
                chosen = ok[0]
            chosen = next(c for c in cands if c["key"] == chosen["key"] and "duplicate_of" not in c)
            for c in listed:
                c["chosen"] = c["candidate"] == chosen["candidate"]
            if chosen.get("done"):
                res.plan_candidates.append({"attempt": res.attempts, "index": index, "chosen": "done",
                                            "candidates": listed})
                return "done", None
            res.steps.append(_step_record(res.attempts, index, chosen["_ga"], chosen["_claimed"], chosen["verdict"],
                                          chosen["feedback"], chosen["_fields"], chosen["_perr"], listed))
            res.prefixes.append([str(a) for a in actions])
            return "step", (chosen["_ga"], chosen["_claimed"])
        judged = [c for c in cands if "_ga" in c and "duplicate_of" not in c]
        if judged:
            c = judged[0]
            res.steps.append(_step_record(res.attempts, index, c["_ga"], c["_claimed"], c["verdict"], c["feedback"],
                                          c["_fields"], c["_perr"], listed))
            res.prefixes.append([str(a) for a in actions])
        else:
            self._record_failure(res, index, cands[0].get("error", ""), actions, cands[0].get("action", ""))
            res.steps[-1].candidates = listed
        distinct = list(dict.fromkeys(c["feedback"] for c in cands if c.get("feedback")))
        fb = distinct[0] if len(distinct) == 1 else (
            f"None of the {len(cands)} proposals for step {index + 1} was accepted: " + " ".join(distinct))
        return "reject", (fb, [judged[0]["_ga"]] if judged else [])

    def _whole_proposals(self, res: LoopResult, belief: Task, vocab: Vocabulary, base_ctx: dict[str, Any],
                         start: State, base: list[GroundAction], planner: TypedStep, extra: dict[str, Any],
                         refinement: int, max_steps: int) -> _Outcome:
        """k whole plans: vote submits the plan proposed most often (self-consistency; judged as one plan is);
        first_accepted judges them in turn and submits the first the validator accepts."""
        t = max(self.schedule.planning.at(refinement), self.method.proposal_temperature)
        listed: list[dict[str, Any]] = []
        plans: list[list[Any] | None] = []

        def sample(i: int) -> None:
            cand: dict[str, Any] = {"candidate": i + 1}
            with UsageMeter() as usage, transcript_context(candidate=i + 1):
                try:
                    p = planner(vocab=vocab, temperature=t, sample=i, domain=self.domain_text, goal=base_ctx["goal"],
                                current_state=sorted(start), previous_actions=[str(a) for a in base], **extra)
                    plan = list(p.plan)
                    cand["plan"] = [str(x.action) for x in plan]
                except StepFailure as exc:
                    plan = None
                    cand["error"] = exc.reason
            cand.update(calls=usage.lm_calls, prompt_tokens=usage.prompt_tokens,
                        completion_tokens=usage.completion_tokens)
            listed.append(cand)
            plans.append(plan)

        entry = {"attempt": res.attempts, "select": self.method.select, "candidates": listed}
        res.plan_candidates.append(entry)
        if self.method.select == "vote":
            for i in range(self.method.proposals):
                sample(i)
            keys = [tuple(c["plan"]) if "plan" in c else None for c in listed]
            counts: dict[Any, int] = {}
            for k in keys:
                if k is not None:
                    counts[k] = counts.get(k, 0) + 1
            for c, k in zip(listed, keys):
                c["count"] = counts.get(k, 0) if k is not None else 0
            if not counts:
                self._record_failure(res, len(base), listed[0]["error"], list(base))
                return _Outcome(False, [], [], f"The plan could not be read: {listed[0]['error']}.")
            best = max(counts.values())
            i = next(j for j, k in enumerate(keys) if k is not None and counts[k] == best)
            entry["chosen"] = i + 1
            out = self._run_steps(res, belief, vocab, base_ctx, start, base, planner, extra, refinement, max_steps,
                                  plans[i])
            listed[i]["accepted"] = out.accepted if self.method.has_validator else None
            return out
        out = None
        for i in range(self.method.proposals):
            sample(i)
            if plans[i] is None:
                continue
            dup = next((j for j in range(i) if plans[j] is not None and listed[j]["plan"] == listed[i]["plan"]), None)
            if dup is not None:  # the same plan again: judged once
                listed[i].update(duplicate_of=dup + 1, accepted=listed[dup].get("accepted"))
                continue
            with transcript_context(candidate=i + 1):
                out = self._run_steps(res, belief, vocab, base_ctx, start, base, planner, extra, refinement,
                                      max_steps, plans[i])
            listed[i]["accepted"] = out.accepted
            if out.accepted:
                entry["chosen"] = i + 1
                return out
        if out is None:
            self._record_failure(res, len(base), listed[-1].get("error", ""), list(base))
            return _Outcome(False, [], [], f"The plan could not be read: {listed[-1].get('error', '')}.")
        return out

    def _search(self, res: LoopResult, belief: Task, vocab: Vocabulary, base_ctx: dict[str, Any], start: State,
                base: list[GroundAction], planner: TypedStep, extra: dict[str, Any], refinement: int,
                max_steps: int) -> _Outcome:
        """`search: beam | dfs` (pipelines.search): the tree goes into ``res.search``, the branch it ends on
        into the steps."""
        counter = iter(range(1, 10**9))
        root = Node(0, None, len(base), None, frozenset(start), status="root", payload={"actions": list(base)})

        def expand(node: Node) -> list[Node]:
            actions = node.payload["actions"]
            with transcript_context(node=node.id):
                cands = self._candidates(res, belief, vocab, base_ctx, planner, extra, node.state, actions,
                                         node.depth, refinement, lazy=False)
            kids: list[Node] = []
            by_key: dict[Any, Node] = {}
            for c in cands:
                if c["key"] is not None and c["key"] in by_key:
                    by_key[c["key"]].count += 1
                    by_key[c["key"]].info["samples"].append(c["candidate"])
                    continue
                info = {"samples": [c["candidate"]], "calls": c["calls"], "prompt_tokens": c["prompt_tokens"],
                        "completion_tokens": c["completion_tokens"]}
                fields = c.get("_fields") or {}
                info.update({k: fields[k] for k in ("votes", "critics", "reason") if fields.get(k)})
                if c.get("error"):
                    info["error"] = c["error"]
                done = bool(c.get("done"))
                status = "unreadable" if c.get("error") else ("rejected" if c.get("verdict") is False else "accepted")
                kid = Node(next(counter), node.id, node.depth + (0 if done else 1), c.get("action") or None,
                           node.state if done else c.get("_claimed", node.state), verdict=c.get("verdict"),
                           status=status, feedback=c.get("feedback", ""), done=done, info=info,
                           payload={"actions": actions if done else actions + [c["_ga"]] if "_ga" in c else actions,
                                    "cand": c, "before": node.state, "prefix": list(actions)})
                kids.append(kid)
                if c["key"] is not None:
                    by_key[c["key"]] = kid
            return kids

        def end(node: Node) -> tuple[bool, str]:
            with transcript_context(node=node.id):
                gv, gfb, votes = self._goal_chain(base_ctx, vocab, node.state, node.payload["actions"], refinement)
            if votes:
                node.info["goal_votes"] = votes
            return gv is not False, gfb

        found = run_search(self.method.search, root, expand, end, width=self.method.width,
                           max_expansions=self.method.max_expansions, max_depth=max_steps,
                           is_goal=lambda n: belief.is_goal(n.state))
        res.search.append({"attempt": res.attempts, **found.tree(self.method.search, self.method.width,
                                                               self.method.max_expansions)})
        steps: list[tuple[GroundAction, State]] = []
        for node in found.path():
            c = node.payload["cand"]
            if node.done or "_ga" not in c:
                continue
            res.steps.append(_step_record(res.attempts, len(node.payload["prefix"]), c["_ga"], c["_claimed"],
                                          c["verdict"], c["feedback"], c["_fields"], c["_perr"]))
            res.steps[-1].candidates = None
            res.prefixes.append([str(a) for a in node.payload["prefix"]])
            steps.append((c["_ga"], c["_claimed"]))
        if found.solution is not None:
            res.goal_check = True if self.method.checks_goal else None
            return _Outcome(True, steps, [a for a, _ in steps])
        cut = [n for n in found.nodes if n.feedback and n.status in ("rejected", "unreadable", "goal_rejected")]
        if any(n.status == "goal_rejected" for n in found.nodes):
            res.goal_check = False
        why = "the search ran out of expansions" if not found.exhausted else "every branch was cut"
        fb = (f"No plan was found ({why}, {found.expansions} node(s) expanded)."
              + ("" if not cut else " The validator cut: " + " ".join(dict.fromkeys(n.feedback for n in cut[-3:]))))
        return _Outcome(False, steps, [a for a, _ in steps], fb)

    def _classical(self, res: LoopResult, belief: Task, start: State, base: list[GroundAction],
                   max_steps: int) -> _Outcome:
        """LLM+P: the classical planner plans on the belief task (from `start`), one pass. Each planned
        action is recorded with the state the belief reaches (the scorer labels it with the truth). The
        plan is not cut at max_steps, which bounds a model that loops: a planner's plan is finite."""
        task = belief
        if start != belief.init:  # after an executed prefix: plan from the observed state
            pm = belief.problem
            task = self.domain.task(ProblemModel(pm.name, pm.domain_name, dict(pm.objects), frozenset(start),
                                                 pm.goal_pos, pm.goal_neg, source="observed state"))
        spec = STEPS["classical_plan"]
        out = spec.fn({"belief_task": task, "domain_spec": self.domain, "planner": self.settings.planner})
        res.planner = {k: out[k] for k in ("planner_status", "planner", "planner_seconds", "planner_cost",
                                           "planner_message")}
        if out["planner_status"] != "solved":
            res.error = f"planner: {out['planner_status']}: {out['planner_message']}".rstrip(": ")
            return _Outcome(False, [], [], res.error)
        steps: list[tuple[GroundAction, State]] = []
        actions = [task.parse_action(text) for text in out["plan"]]
        trace = task.simulate(actions, start)  # the planner's plan applies on the task it planned
        for k, ga in enumerate(actions):
            index = len(base) + k
            state = trace.states[k + 1] if k + 1 < len(trace.states) else trace.final
            steps.append((ga, state))
            res.steps.append(StepRecord(attempt=res.attempts, index=index, action=str(ga), claimed_state=sorted(state)))
            res.prefixes.append([str(a) for a in base] + [str(a) for a, _ in steps[:-1]])
        return _Outcome(True, steps, [a for a, _ in steps])

    def _record_failure(self, res: LoopResult, index: int, reason: str, actions: list[GroundAction],
                        action: str = "") -> None:
        res.steps.append(StepRecord(attempt=res.attempts, index=index, action=action, verdict=None,
                                    parse_error=reason, feedback=reason))
        res.prefixes.append([str(a) for a in actions])

    # ------------------------------------------------------------------------------------ validation
    def base_context(self, goal: list[str], external_task: Task) -> dict[str, Any]:
        """The inputs every validator and goal step may read besides the step's own (`STEP_INPUTS`)."""
        return {"goal": goal, "domain": self.domain_text, "inverses": self.inverses,
                "external_task": external_task, "domain_spec": self.domain}

    def check_step(self, base_ctx: dict[str, Any], vocab: Vocabulary, index: int, before: State, ga: GroundAction,
                   claimed: State, actions: list[GroundAction], refinement: int
                   ) -> tuple[bool | None, str, dict[str, Any], str]:
        """The method's validator chain on one step, as an episode runs it: (verdict, feedback, the
        validator's fields, the parse error). `ip-verify` judges given plans with it."""
        return self._check_step(base_ctx, vocab, index, before, ga, claimed, actions, refinement)

    def check_goal(self, base_ctx: dict[str, Any], vocab: Vocabulary, state: State, actions: list[GroundAction],
                   refinement: int) -> tuple[bool | None, str]:
        """The method's goal chain on a plan's final state, as an episode runs it: (verdict, feedback)."""
        return self._check_goal(base_ctx, vocab, state, actions, refinement)

    def _check_step(self, base_ctx: dict[str, Any], vocab: Vocabulary, index: int, before: State, ga: GroundAction,
                    claimed: State, actions: list[GroundAction], refinement: int
                    ) -> tuple[bool | None, str, dict[str, Any], str]:
        if not self.method.critics:
            return self._check_chain(self.method.step_entries, self.method.fallback_entries, self.method.fallback_mode,
                                     base_ctx, vocab, index, before, ga, claimed, actions, refinement)
        # a critic panel (pipelines.panel): every critic judges the step, `combine` decides
        verdicts: list[dict[str, Any]] = []
        merged: dict[str, Any] = {}
        errors: list[str] = []
        for name, entries, fallback, mode in self.method.critic_chains():
            with transcript_context(critic=name):
                v, fb, fields, perr = self._check_chain(entries, fallback, mode, base_ctx, vocab, index, before, ga,
                                                        claimed, actions, refinement)
            verdicts.append({"critic": name, "verdict": v, "feedback": fb, "reason": fields.get("reason"),
                             **({"votes": fields["votes"]} if fields.get("votes") else {}),
                             **({"parse_error": perr} if perr else {})})
            for k, value in fields.items():
                if k == "votes":
                    merged.setdefault("votes", {}).update(value)
                else:
                    merged.setdefault(k, value)
            if perr:
                errors.append(perr)
        ok, feedback = combine(verdicts, self.method.combine)
        merged["critics"] = {"combine": self.method.combine, "verdicts": verdicts}
        return ok, feedback, merged, "; ".join(errors)

    def _check_chain(self, entries: list[StepEntry], fallback: list[StepEntry], mode: str, base_ctx: dict[str, Any],
                     vocab: Vocabulary, index: int, before: State, ga: GroundAction, claimed: State,
                     actions: list[GroundAction], refinement: int) -> tuple[bool | None, str, dict[str, Any], str]:
        """One validator chain on one step (the method's steps, or one critic of its panel)."""
        if not entries:
            return None, "", {}, ""
        ctx = Context({**base_ctx, "current_state": sorted(before), "action": str(ga), "claimed_state": sorted(claimed),
                       "previous_actions": [str(a) for a in actions]})
        reads_inverse = any("inverses" in e.spec.inputs for e in entries)
        no_inverse = self.domain.no_inverse(ga.name) if reads_inverse else None
        extra: dict[str, Any] = {}
        if no_inverse is not None:  # nothing undoes this action: the method's no_inverse setting judges it
            extra = {"no_inverse": no_inverse, "fallback": mode}
            if mode in ("reject", "skip"):
                why = (f"{ga.name} has no inverse ({no_inverse})" + ("" if self.method.no_inverse == mode else
                       "; the method has no state check to fall back on (no_state_check)"))
                if mode == "skip":
                    return True, "", {**extra, "reason": f"accepted unchecked: {why}"}, ""
                fb = f"Step {index + 1} {ga} cannot be checked: {why}; this method rejects such steps."
                return False, fb, {**extra, "feasible": False, "reason": f"rejected unchecked: {why}"}, ""
            entries = fallback
        try:
            with transcript_context(**({"no_inverse": extra["fallback"]} if extra else {})):
                run_chain(entries, ctx, self.step_module, vocab=vocab,
                          temperature=self.schedule.validation.at(refinement),
                          vote_temperature=self.method.vote_temperature)
        except StepFailure as exc:
            fields = {**_fields(ctx), **extra}
            return (False, f"Step {index + 1} {ga} could not be checked: {exc.reason}.", fields, str(exc))
        fields = {**_fields(ctx), **extra}
        ok = bool(ctx.get("feasible"))
        if ok:
            return True, "", fields, ""
        return False, ctx.get("feedback") or _feedback(index, ga, fields), fields, ""

    def _check_goal(self, base_ctx: dict[str, Any], vocab: Vocabulary, state: State, actions: list[GroundAction],
                    refinement: int) -> tuple[bool | None, str]:
        verdict, feedback, _ = self._goal_chain(base_ctx, vocab, state, actions, refinement)
        return verdict, feedback

    def _goal_chain(self, base_ctx: dict[str, Any], vocab: Vocabulary, state: State, actions: list[GroundAction],
                    refinement: int) -> tuple[bool | None, str, dict[str, Any]]:
        """(verdict, feedback, the votes of goal steps with votes > 1) of the method's goal chain."""
        entries = self.method.goal_entries
        if not entries:
            return None, "", {}
        ctx = Context({**base_ctx, "final_state": sorted(state), "actions": [str(a) for a in actions]})
        try:
            run_chain(entries, ctx, self.step_module, vocab=vocab, temperature=self.schedule.validation.at(refinement),
                      vote_temperature=self.method.vote_temperature)
        except StepFailure as exc:
            return False, f"The goal could not be checked: {exc.reason}.", ctx.votes
        if bool(ctx.get("goal_reached")):
            return True, "", ctx.votes
        if ctx.get("feedback"):
            return False, ctx.get("feedback"), ctx.votes
        reason = str(ctx.get("reason") or "").strip()
        return False, "The plan does not reach the goal" + (f": {reason.rstrip('.')}." if reason else "."), ctx.votes


def _accepted(cand: dict[str, Any]) -> bool:
    """A candidate the validator did not reject (a method without validator rejects none); done counts."""
    return not cand.get("error") and cand.get("verdict") is not False


def _public(cand: dict[str, Any]) -> dict[str, Any]:
    """A candidate as the step record lists it: every field but the parsed objects; its votes and critics."""
    out = {k: v for k, v in cand.items() if not k.startswith("_") and k != "key"}
    fields = cand.get("_fields") or {}
    out.update({k: fields[k] for k in ("votes", "critics") if fields.get(k)})
    return out


def _step_record(attempt: int, index: int, ga: GroundAction, claimed: State, verdict: bool | None, fb: str,
                 fields: dict[str, Any], parse_error: str, candidates: list[dict[str, Any]] | None = None) -> StepRecord:
    return StepRecord(
        attempt=attempt, index=index, action=str(ga), claimed_state=sorted(claimed), verdict=verdict,
        feedback=fb, parse_error=parse_error, inverse_action=fields.get("inverse_action"),
        inverted_state=fields.get("inverted_state"), difference=fields.get("difference"),
        validator_state=fields.get("resulting_state"), validator_state_correct=fields.get("state_correct"),
        reason=fields.get("reason"), no_inverse=fields.get("no_inverse"), fallback=fields.get("fallback"),
        votes=fields.get("votes"), critics=fields.get("critics"), candidates=candidates)


_RECORDED = ("resulting_state", "state_correct", "inverse_action", "inverted_state", "difference", "feasible", "reason")


def _fields(ctx: Context) -> dict[str, Any]:
    out = {k: ctx.get(k) for k in _RECORDED if k in ctx}
    if ctx.votes:
        out["votes"] = dict(ctx.votes)
    return out


def _feedback(index: int, action: GroundAction, ctx: dict[str, Any]) -> str:
    reason = str(ctx.get("reason") or "").strip()
    text = f"Step {index + 1} {action} is wrong"
    text += f": {reason.rstrip('.')}." if reason and reason.lower() != "ok" else "."
    diff = ctx.get("difference")
    if diff:
        inverse = ctx.get("inverse_action")
        undo = f"Undoing it with {inverse}" if inverse else "Undoing it"
        text += f" {undo} does not return to the state before it; they differ in {' & '.join(diff)}."
    elif ctx.get("state_correct") is False and ctx.get("resulting_state") is not None:
        text += f" The state after it should be: {' '.join(ctx['resulting_state'])}."
    return text
