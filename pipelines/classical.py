"""The classical planning step: LLM+P's planner, as a computed step of phase "plan".

A method with ``plan_mode: classical`` (conf/method/llm_plus_p.yaml) plans with this step instead of the
model's planning steps: the model's translation (the belief task: its initial state and goal over the
domain) is rendered as a PDDL problem file, the run's planner (`planner.*` in conf/config.yaml: the
built-in optimal A* for a small problem, Fast Downward otherwise) plans on it, and the plan is handed back
as the episode's plan. The true problem is never seen here: the simulator judges the plan afterwards
(`ip_runtime.scoring`), and the scorer's ``translation_ok`` beside ``planner_status`` tells a translation
error from a planning error.

    register_step("classical_plan", fn=classical_plan, inputs=("belief_task", "domain_spec", "planner"),
                  outputs=CLASSICAL_OUTPUTS, phase="plan")
"""

from __future__ import annotations

from typing import Any

from pipelines.contract import register_step

__all__ = ["classical_plan", "task_pddl", "CLASSICAL_OUTPUTS"]

CLASSICAL_OUTPUTS = ("plan", "planner_status", "planner", "planner_seconds", "planner_cost", "planner_message")


def task_pddl(domain: Any, task: Any) -> str:
    """A task as a PDDL problem file over the domain (its objects other than the domain's constants, its
    initial state and its goal), as the planner reads it."""
    constants = domain.model.constants
    objects = {o: t for o, t in task.problem.objects.items() if o not in constants}
    return domain.problem_pddl(task.problem.name, 0, sorted(task.init), list(task.problem.goal_pos),
                               list(task.problem.goal_neg), objects=objects)


def classical_plan(x: dict[str, Any]) -> dict[str, Any]:
    """Plan the belief task with the run's classical planner; the plan as action strings (empty without one)."""
    from ip_runtime.planning.generators import domain_text
    from ip_runtime.planning.planner import plan_task

    task, domain, planner = x["belief_task"], x["domain_spec"], x["planner"]
    ref = plan_task(task, domain_text(domain), task_pddl(domain, task), planner,
                    max_expansions=domain.spec.reference_search)
    return {"plan": [str(a) for a in ref.actions] if ref.solved else [], "planner_status": ref.status,
            "planner": ref.planner, "planner_seconds": ref.seconds,
            "planner_cost": ref.cost if ref.solved else None, "planner_message": ref.message}


register_step("classical_plan", fn=classical_plan, inputs=("belief_task", "domain_spec", "planner"),
              outputs=CLASSICAL_OUTPUTS, phase="plan", replace=True)
