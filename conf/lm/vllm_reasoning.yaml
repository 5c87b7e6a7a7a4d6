# A served reasoning model: vLLM with its reasoning parser, which sends the thinking as the message's
# `reasoning_content` and the answer alone as its `content` (docs/reasoning.md):
#   vllm serve deepseek-ai/DeepSeek-R1-Distill-Qwen-7B --reasoning-parser deepseek_r1 --port 8000
#   ip-run lm=vllm_reasoning        (lm.model=hosted_vllm/<served name> for another model; Qwen3: --reasoning-parser qwen3)
# Without the parser the thinking arrives as <think>...</think> before the answer in `content`: it is split
# off all the same, never parsed as the answer. Either way it is kept in transcripts.jsonl (`reasoning`),
# shown in the viewer beside its call, and the reported reasoning tokens are counted (`reasoning_tokens`).
name: vllm_reasoning
backend: litellm
model: hosted_vllm/deepseek-ai/DeepSeek-R1-Distill-Qwen-7B
api_base: http://127.0.0.1:8000/v1
api_key_env: VLLM_API_KEY          # sent when set (servers started with --api-key); optional
api_key_required: false
engine: litellm
structured: json_schema            # with a reasoning parser vLLM constrains the answer only, after the thinking ends
repair: 0
timeout_s: 1800                    # thinking is long: thousands of tokens per call on a small GPU
num_retries: 2                     # re-sends only after the server said it failed (HTTP 429/5xx, refused connection)
retry_timeouts: false              # a local server may still compute a request its client gave up on: no re-send
breaker: 5                         # stop after this many episodes in a row end in infrastructure errors (exit 3); 0: never
max_tokens: 8192                   # the thinking counts against the cap: a small cap cuts it off before any answer
temperature: 0.0                   # R1's card suggests 0.5-0.7 against repetition; 0 keeps runs reproducible
temperature_range: [0.0, 2.0]
seed: 0
reasoning_effort: null             # vLLM's R1 parser takes no effort; hosted models do (docs/reasoning.md)
max_string_length: 400             # caps added to free strings / arrays, so a grammar-bound answer ends
max_array_items: 32
cache: true
