# Google Gemini: lm=gemini. Needs GEMINI_API_KEY in the environment (checked before anything runs).
# The paper's validator runs Gemini at temperature 2.0, the top of its range.
name: gemini
backend: litellm
model: gemini/gemini-2.5-flash-lite  # 1.5 Flash is retired by Google and gone from litellm's model map;
                                    # 2.5 Flash-Lite takes a JSON schema (responseJsonSchema) and spends no
                                    # thinking tokens out of the completion cap
api_base: null
api_key_env: GEMINI_API_KEY
api_key_required: true
engine: litellm
structured: json_schema      # litellm sends it as generationConfig.responseJsonSchema (+ responseMimeType
                             # application/json); regex patterns are left out (Gemini has none) and checked here
repair: 0
timeout_s: 60
num_retries: 5
retry_timeouts: true
breaker: 5                   # stop after this many episodes in a row end in infrastructure errors (exit 3); 0: never
max_tokens: 2048             # litellm: generationConfig.maxOutputTokens
temperature: 0.0
temperature_range: [0.0, 2.0]  # Gemini accepts 0..2
seed: 0
reasoning_effort: null       # a reasoning model: none|minimal|low|medium|high, as litellm's reasoning_effort; null: not sent
max_string_length: null
max_array_items: null
cache: true
