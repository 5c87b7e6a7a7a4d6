# OpenAI: lm=openai. Needs OPENAI_API_KEY in the environment (checked before anything runs).
name: openai
backend: litellm
model: openai/gpt-4o-mini
api_base: null               # null = the provider's default endpoint
api_key_env: OPENAI_API_KEY
api_key_required: true
engine: auto                 # DSPy engine: auto (native lm15 when it can, else litellm) | lm15 | litellm
timeout_s: 60                # per call
num_retries: 5               # rate limits, server errors and timeouts, with exponential back-off
max_tokens: 2048
temperature: 0.0
temperature_range: [0.0, 2.0]  # OpenAI accepts 0..2
cache: true
