# @package _global_
# ip-run -m experiment=paper_gpt4o_mini        (needs OPENAI_API_KEY)
# The paper's GPT-4o-mini run: translation at temperature 0; planning and validation +0.1 per
# refinement from 0 up to 0.4. Hosted model: 8 episodes at once per job (rate limits back off and retry).
defaults:
  - paper
  - override /lm: openai
  - override /schedule: gpt4o_mini

workers: 8
