# Ablation: zero-shot (no few-shot demos).
defaults:
  - inverse_prompt
name: inverse_prompt_nodemos
demos: none
