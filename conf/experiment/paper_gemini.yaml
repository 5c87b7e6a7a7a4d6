# @package _global_
# ip-run -m experiment=paper_gemini            (needs GEMINI_API_KEY)
# The paper's Gemini-1.5-Flash run: translation at temperature 1; planning from 1.0, +0.1 per refinement,
# up to 1.4; validation at 2. Hosted model: 8 episodes at once per job.
defaults:
  - paper
  - override /lm: gemini
  - override /schedule: gemini

workers: 8
