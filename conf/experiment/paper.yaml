# @package _global_
# ip-run -m experiment=paper [lm=<model>] [hydra/launcher=joblib] [hydra.sweep.dir=<dir> to resume]
# The paper's protocol (§IV-A): 3 domains × N ∈ {3, 4} × 20 randomized cases × 4 methods, seeds fixed,
# at most 10 refinements. One sweep job per domain × N × method cell (24 jobs), each in a subdirectory
# named after its cell, so `ip-report <sweep dir>` reads the whole grid.
count: 20
seed: 0
max_refinements: 10

hydra:
  sweeper:
    params:
      domain: ballmoving,blocksworld,cooking
      n: 3,4
      method: no_validator,external_validator,self_correction,inverse_prompt
  sweep:
    dir: multirun/paper-${lm.name}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${domain.name}-n${n}/${method.name}
