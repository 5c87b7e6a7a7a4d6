# @package _global_
# ip-run -m experiment=smoke [hydra/launcher=joblib]
# A quick check of the whole chain (and CI's): 2 domains × 2 methods × 1 case, N=3, one refinement.
# Then: ip-report <sweep dir>.
n: 3
count: 1
seed: 0
max_refinements: 1

hydra:
  sweeper:
    params:
      domain: blocksworld,ballmoving
      method: no_validator,inverse_prompt
  sweep:
    dir: multirun/smoke/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${domain.name}-n${n}/${method.name}
