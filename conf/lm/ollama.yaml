# A local Ollama server: lm=ollama lm.model=ollama_chat/<model pulled in ollama>.
name: ollama
backend: litellm
model: ollama_chat/llama3.1
api_base: http://127.0.0.1:11434   # Ollama's native API (litellm's ollama_chat route), no /v1
api_key_env: null                  # keyless
engine: litellm                    # litellm speaks Ollama's native API at this address
structured: ollama_format          # the schema as Ollama's `format`, which it enforces with a grammar
repair: 0
timeout_s: 600                     # local models are slow; a long prompt on a CPU can take minutes
num_retries: 2                     # re-sends only after the server said it failed (HTTP error, refused connection)
retry_timeouts: false              # a local server may still compute a request its client gave up on: no re-send
breaker: 5                         # stop after this many episodes in a row end in infrastructure errors (exit 3); 0: never
max_tokens: 2048                   # litellm: options.num_predict
temperature: 0.0                   # litellm: options.temperature
temperature_range: [0.0, 2.0]
seed: 0                            # litellm: options.seed
reasoning_effort: null       # a reasoning model: none|minimal|low|medium|high, as litellm's reasoning_effort; null: not sent
max_string_length: 400             # caps added to free strings / arrays, so a grammar-bound answer ends
max_array_items: 32
cache: true
