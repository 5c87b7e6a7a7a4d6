# Ablation: the validator's sub-steps in one fused call instead of separate calls.
defaults:
  - inverse_prompt
name: inverse_prompt_fused
steps: [inverse_validate, check_goal]
