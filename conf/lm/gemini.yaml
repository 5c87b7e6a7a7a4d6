# Google Gemini: lm=gemini. Needs GEMINI_API_KEY in the environment (checked before anything runs).
# The paper's validator runs Gemini at temperature 2.0, the top of its range.
name: gemini
backend: litellm
model: gemini/gemini-1.5-flash
api_base: null
api_key_env: GEMINI_API_KEY
api_key_required: true
engine: auto
timeout_s: 60
num_retries: 5
max_tokens: 2048
temperature: 0.0
temperature_range: [0.0, 2.0]  # Gemini accepts 0..2
cache: true
