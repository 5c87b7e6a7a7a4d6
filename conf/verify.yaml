# ip-verify: judge given plans step by step with a method's validator chain, as an episode would, beside the
# simulator's truth (docs/verify.md):
#   ip-verify plans=plans.jsonl method=external_validator          # a manifest (ip-validate --batch's format)
#   ip-verify plans=outputs/2026-12-17/10-00-00 verify.claims=recorded verify.attempts=all   # an ip-run run
#   ip-verify -m plans=plans.jsonl method=inverse_prompt,self_correction lm=openai
# The method, model and schedule groups and the episode settings (max_tokens, adapter, cache ...) are
# ip-run's, from config.yaml; every key is checked (ip_runtime.verify.VerifyConfig): a typo fails loudly.
defaults:
  - config
  - _self_

plans: null               # a manifest (JSON lines: domain, problem, plan | plan_text, id, task_text, names)
                          # or an ip-run run directory (its episodes.jsonl and problems/)
verify:
  claims: effects         # the state each step claims: effects (the action's effects on the true state before
                          # it, preconditions or not) | true (the true next state; unchanged where the action
                          # does not apply) | recorded (the run's own claims; plans=<run dir> only)
  all_steps: false        # false: a plan's verdict is its first rejected step (later steps not judged)
  attempts: final         # plans=<run dir>: final (each episode's final plan) | all (every attempt's steps)
  names: null             # a YAML name map: a benchmark's action/object/predicate names -> the domain's
  unreadable: invalid     # a plan step the problem cannot ground (unknown action or object, wrong arity, not an
                          # action): invalid (the plan is invalid there, as VAL judges it, and rejected there, as
                          # an episode rejects an answer it cannot ground) | error (bad input, exit 2, as ip-validate)
workers: 1                # plans at once (threads); >1 only for hosted or served models

hydra:
  run:
    dir: outputs/verify/${now:%Y-%m-%d}/${now:%H-%M-%S}
  sweep:
    dir: multirun/verify/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}
