# OpenAI's reasoning models (o1, o3, o4-mini, gpt-5) take temperature 1 only: every step at 1.0, no schedule.
#   ip-run lm=openai lm.model=openai/o4-mini lm.temperature=1.0 lm.max_tokens=16000 lm.reasoning_effort=low schedule=reasoning
name: reasoning
translation: {start: 1.0, step: 0.0, cap: 1.0}
planning: {start: 1.0, step: 0.0, cap: 1.0}
validation: {start: 1.0, step: 0.0, cap: 1.0}
