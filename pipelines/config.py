"""Typed forms of the `method` and `schedule` config nodes: a typo or an impossible combination fails
loudly with a message naming the key."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, model_validator

from signatures.steps import SIGNATURES

__all__ = ["MethodConfig", "Ramp", "Schedule", "VALIDATOR_STEPS"]

# The steps each validator kind may name, in the order a config may list them.
VALIDATOR_STEPS: dict[str, set[str]] = {
    "none": set(),
    "external": {"check_preconditions", "check_goal"},
    "standard": {"standard_validate", "check_goal"},
    "inverse": {"verify_state", "invert_action", "diff_states", "verdict", "inverse_validate", "check_goal"},
}


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class MethodConfig(_Strict):
    """What a method runs. `steps` are the validator's steps, in order; `check_goal` runs once, on the
    final state of a plan, wherever it is listed."""

    name: str
    validator: Literal["none", "external", "standard", "inverse"]
    steps: list[str] = []
    difference: Literal["model", "computed"] = "model"  # computed: symmetric difference of the model's states
    verdict: Literal["model", "computed"] = "model"  # computed: feasible iff state correct and no difference
    replan_from: Literal["scratch", "prefix"] = "scratch"  # after a rejection: from s0, or keep accepted steps
    plan_mode: Literal["stepwise", "whole"] = "stepwise"
    demos: str = "default"  # default (the domain's demos.yaml) | none | a path to a demos file
    max_demos: int = 1  # per step
    replan_on_execution: bool = True  # re-plan when an executed step's observed state differs
    external_state: Literal["truth", "belief"] = "truth"  # external validator: simulate the real problem, or the translation
    programs: dict[str, str] = {}  # step name -> a saved step program (ip-optimize), loaded over the step's demos

    @model_validator(mode="after")
    def _steps_fit_validator(self) -> "MethodConfig":
        allowed = VALIDATOR_STEPS[self.validator]
        bad = [s for s in self.steps if s not in allowed]
        if bad:
            raise ValueError(
                f"steps {bad} are not steps of validator {self.validator!r} (allowed: {sorted(allowed)})"
            )
        unknown = sorted(set(self.programs) - set(SIGNATURES))
        if unknown:
            raise ValueError(f"programs names {unknown}, which are not steps (known: {sorted(SIGNATURES)})")
        if len(set(self.steps)) != len(self.steps):
            raise ValueError(f"steps lists a step twice: {self.steps}")
        if self.validator == "inverse":
            step_set = set(self.steps) - {"check_goal"}
            if "inverse_validate" in step_set and len(step_set) > 1:
                raise ValueError("inverse_validate is the fused form of the other steps: list it alone (with check_goal)")
            if "inverse_validate" not in step_set and "verdict" not in step_set and self.verdict == "model":
                raise ValueError("an inverse validator needs a verdict step (or verdict: computed)")
        return self

    @property
    def has_validator(self) -> bool:
        return self.validator != "none"

    @property
    def step_steps(self) -> list[str]:
        return [s for s in self.steps if s != "check_goal"]

    @property
    def checks_goal(self) -> bool:
        return "check_goal" in self.steps


class Ramp(_Strict):
    """Temperature ``min(start + step * k, cap)`` at refinement (or retry) ``k``."""

    start: float = 0.0
    step: float = 0.0
    cap: float = 0.0

    def at(self, k: int) -> float:
        return round(min(self.start + self.step * k, max(self.cap, self.start)), 6)


class Schedule(_Strict):
    name: str = "custom"
    translation: Ramp = Ramp()
    planning: Ramp = Ramp(step=0.1, cap=0.4)
    validation: Ramp = Ramp(step=0.1, cap=0.4)
