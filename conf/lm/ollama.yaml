# A local Ollama server: lm=ollama lm.model=ollama_chat/<model pulled in ollama>.
name: ollama
backend: litellm
model: ollama_chat/llama3.1
api_base: http://127.0.0.1:11434   # Ollama's native API (litellm's ollama_chat route), no /v1
api_key_env: null                  # keyless
engine: litellm                    # litellm speaks Ollama's native API at this address
timeout_s: 300                     # local models are slow
num_retries: 3
max_tokens: 2048
temperature: 0.0
temperature_range: [0.0, 2.0]
cache: true
