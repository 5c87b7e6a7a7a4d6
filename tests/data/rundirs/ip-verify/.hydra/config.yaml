domain:
  name: blocksworld
  path: null
method:
  name: inverse_prompt
  validator: inverse
  steps:
  - verify_state
  - invert_action
  - diff_states
  - verdict
  - check_goal
  difference: model
  verdict: model
  plan_mode: stepwise
  replan_from: scratch
  demos: default
  max_demos: 1
  no_inverse: state_check
  no_state_check: reject
lm:
  name: embedded
  backend: embedded
  model: local/smollm2
  api_base: null
  structured: json_schema
  repair: 0
  model_path: null
  n_ctx: 8192
  n_threads: null
  n_batch: 512
  prompt_cache_slots: 16
  grammar_sampling: check_first
  seed: 0
  temperature: 0.0
  temperature_range:
  - 0.0
  - 2.0
  max_tokens: 512
  max_string_length: 400
  max_array_items: 32
  num_retries: 0
  retry_timeouts: false
  breaker: 5
  cache: true
runtime:
  name: symbolic
  fault_rate: 0.0
  fault_actions: []
schedule:
  name: gpt4o_mini
  translation:
    start: 0.0
    step: 0.0
    cap: 0.0
  planning:
    start: 0.0
    step: 0.1
    cap: 0.4
  validation:
    start: 0.0
    step: 0.1
    cap: 0.4
'n': 3
count: 2
seed: 0
max_refinements: 10
problems: null
workers: 1
cache: false
cache_dir: null
translate: true
translation_attempts: 3
execute: false
max_steps: null
max_steps_factor: 2.0
min_steps: 4
max_tokens: 192
adapter: json
program: null
planner:
  kind: auto
  time_limit_s: 30
  optimal: false
  alias: null
  builtin_max_actions: 500
run_dir: null
progress: true
retry_errors: true
plans: /tmp/held/run
verify:
  claims: effects
  all_steps: false
  attempts: final
  names: null
  unreadable: invalid
