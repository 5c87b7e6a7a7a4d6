# LLM+P (Liu et al. 2023): the model translates the task to PDDL (the translation step every method uses:
# initial state and goal), a classical planner plans on the translated problem (the run's planner.*: the
# built-in optimal A* for a small problem, Fast Downward otherwise), and the simulator judges the plan on
# the true problem. No validator and no re-planning: one pass; a plan that fails, or no plan, is the
# episode's result. The records tell a translation error (translation_ok: false, the scorer's comparison
# with the true initial state and goal) from a planning error (planner_status: unsolvable | timeout | error).
name: llm_plus_p
validator: none
steps: []                 # none allowed with plan_mode: classical
plan_mode: classical      # the plan comes from the classical planner, not from the model
replan_from: scratch
replan_on_execution: false  # execute=true: a discrepancy is recorded, not re-planned
demos: default            # the translation step's demo
max_demos: 1
