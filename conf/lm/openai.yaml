# OpenAI: lm=openai. Needs OPENAI_API_KEY in the environment (checked before anything runs).
# Another OpenAI-compatible server: lm.api_base=http://host:port/v1 and lm.structured=<what it takes>
# (json_object_schema for llama-cpp-python's server); the cap then goes out as max_tokens.
name: openai
backend: litellm
model: openai/gpt-4o-mini
api_base: null               # null = the provider's default endpoint
api_key_env: OPENAI_API_KEY
api_key_required: true
engine: litellm              # DSPy engine: litellm (one tested wire mapping for every provider) | auto | lm15
structured: json_schema      # Structured Outputs: response_format json_schema, strict; regex patterns and
                             # length bounds are left out of what is sent (strict mode has none) and checked here
repair: 0                    # re-asks quoting the parse error (0: none, the paper's protocol)
timeout_s: 60                # per request
num_retries: 5               # re-sends after 429/5xx/a dropped connection, with back-off (Retry-After, else 1, 2, 4 ... s)
retry_timeouts: true         # a hosted API answers in seconds: a 60 s silence is a stalled connection
breaker: 5                   # stop after this many episodes in a row end in infrastructure errors (exit 3); 0: never
max_tokens: 2048             # sent as max_completion_tokens to api.openai.com, as max_tokens to any other server
temperature: 0.0
temperature_range: [0.0, 2.0]  # OpenAI accepts 0..2
seed: 0
reasoning_effort: null       # a reasoning model: none|minimal|low|medium|high, as litellm's reasoning_effort; null: not sent
max_string_length: null      # strict mode takes no length bounds
max_array_items: null
cache: true
