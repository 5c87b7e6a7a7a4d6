# Ablation: the planner writes a whole plan at once, then the validator checks it step by step.
defaults:
  - inverse_prompt
name: inverse_prompt_whole
plan_mode: whole
