# @package _global_
# ip-run -m experiment=execution [lm=<model>] [runtime.grasp_fault_rate=0.2]
# The execution study (paper §III-A step 4, §IV-B): accepted plans run on the simulated Franka Panda;
# grasps slip with a seeded probability, the state perceived from the scene is compared with the planned
# one, and a discrepancy becomes feedback for re-planning from the observed state.
defaults:
  - override /runtime: pybullet

execute: true
count: 10
seed: 0
runtime:
  grasp_fault_rate: 0.2

hydra:
  sweeper:
    params:
      domain: blocksworld,ballmoving,cooking
      method: external_validator,self_correction,inverse_prompt
  sweep:
    dir: multirun/execution-${lm.name}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${domain.name}-n${n}/${method.name}
