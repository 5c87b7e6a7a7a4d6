# Any OpenAI-compatible server (vLLM, llama.cpp's llama-server, SGLang ...):
#   lm=vllm lm.api_base=http://127.0.0.1:8000/v1 lm.model=hosted_vllm/<served model name>
name: vllm
backend: litellm
model: hosted_vllm/Qwen2.5-7B-Instruct
api_base: http://127.0.0.1:8000/v1
api_key_env: VLLM_API_KEY          # sent when set (servers started with --api-key); optional
api_key_required: false
engine: litellm
timeout_s: 300
num_retries: 3
max_tokens: 2048
temperature: 0.0
temperature_range: [0.0, 2.0]
cache: true
