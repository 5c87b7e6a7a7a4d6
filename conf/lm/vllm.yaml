# Any OpenAI-compatible server (vLLM, llama.cpp's llama-server, SGLang ...):
#   lm=vllm lm.api_base=http://127.0.0.1:8000/v1 lm.model=hosted_vllm/<served model name>
# llama-cpp-python's server (python -m llama_cpp.server) rejects json_schema: add lm.structured=json_object_schema.
name: vllm
backend: litellm
model: hosted_vllm/Qwen2.5-7B-Instruct
api_base: http://127.0.0.1:8000/v1
api_key_env: VLLM_API_KEY          # sent when set (servers started with --api-key); optional
api_key_required: false
engine: litellm
structured: json_schema            # response_format json_schema: vLLM >= 0.6, llama-server, SGLang; also
                                   # json_object_schema (llama-cpp-python, llama-server) | guided_json (vLLM < 0.12)
repair: 0
timeout_s: 600                     # per request; a CPU server with a long few-shot prompt can take minutes
num_retries: 2                     # re-sends only after the server said it failed (HTTP 429/5xx, refused connection)
retry_timeouts: false              # a local server may still compute a request its client gave up on: no re-send
breaker: 5                         # stop after this many episodes in a row end in infrastructure errors (exit 3); 0: never
max_tokens: 2048
temperature: 0.0
temperature_range: [0.0, 2.0]
seed: 0
reasoning_effort: null       # a reasoning model: none|minimal|low|medium|high, as litellm's reasoning_effort; null: not sent
max_string_length: 400             # caps added to free strings / arrays, so a grammar-bound answer ends
max_array_items: 32
cache: true
