# @package _global_
# ip-run -m experiment=synthetic_study [hydra/launcher=joblib]   then: ip-report <sweep dir>
# What the paper's mechanism predicts, measured on a model of known fallibility (lm=synthetic): the four
# paper methods at three planner error rates (each planning step proposes an inapplicable action with
# probability p and, independently, claims a next state with one atom flipped with probability p) under four
# validator conditions (false accepts 0 or 0.3 × false rejects 0 or 0.15, at every verdict step), 10
# blocksworld problems (N=3) per cell, at most 10 refinements. 48 jobs; ip-report draws synthetic_study.png:
# where inverse prompting helps, where false rejections only cost calls, where false accepts erase the gain.
defaults:
  - override /lm: synthetic

count: 10
seed: 0
n: 3
max_refinements: 10
lm:
  errors:
    inapplicable: ${.state}   # the planner's error p: both kinds at the rate swept as lm.errors.state

hydra:
  sweeper:
    params:
      lm.errors.state: 0,0.1,0.2
      lm.errors.false_accept: 0,0.3
      lm.errors.false_reject: 0,0.15
      method: no_validator,external_validator,self_correction,inverse_prompt
  sweep:
    dir: multirun/synthetic_study/${now:%Y-%m-%d_%H-%M-%S}
    subdir: p${lm.errors.state}-fa${lm.errors.false_accept}-fr${lm.errors.false_reject}/${method.name}
