# ip-optimize: optimise one step's prompt against the simulator, e.g.
#   ip-optimize step=verify optimizer=bootstrap count=8 seed=1 out=outputs/optimize/verify.json
# then use it: ip-run +method.programs.verify_state=outputs/optimize/verify.json seed=0
# Every key below is checked (ip_runtime.optimize.OptimizeConfig): a typo fails loudly. docs/optimize.md.
defaults:
  - domain: blocksworld
  - lm: embedded
  - _self_

step: verify_state        # verify_state (verify) | invert_action | diff_states | verdict | check_goal |
                          # inverse_validate (fused) | standard_validate | plan_next (plan) | translate
optimizer: bootstrap      # bootstrap (BootstrapFewShot) | gepa (needs reflection_lm) | mipro (needs optuna)
n: 3
count: 8                  # problems, split by problem into train and a held-out dev set
seed: 1                   # not ip-run's default 0: optimise on other problems than you evaluate on
per_problem: 4            # examples per problem (translate: one)
dev_fraction: 0.5
exclude_seed: 0           # also leave out every problem ip-run draws with this seed ...
exclude_count: 20         # ... and count (null seed: leave out none)
max_bootstrapped_demos: 4  # demos from the model's own right answers (traces the metric accepts)
max_labeled_demos: 4       # bootstrap: demos in all, topped up with ground-truth examples
max_rounds: 1
reflection_lm: null       # a conf/lm name (gepa: required; mipro: proposes instructions)
budget: light             # gepa / mipro auto budget: light | medium | heavy
max_metric_calls: null    # gepa: a fixed budget instead
temperature: 0.0
max_tokens: 192
adapter: json
cache: true
cache_dir: null
out: null                 # null: outputs/optimize/<domain>-n<N>-<step>-<optimizer>-s<seed>.json
progress: true
