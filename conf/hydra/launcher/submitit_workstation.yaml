# @package hydra.launcher
# ip-run -m experiment=smoke hydra/launcher=submitit_workstation
# Submitit's local executor: the same job layout as Slurm (one process per sweep job, logs under
# <sweep dir>/.submitit), on this machine. A dry run of a cluster setup without a cluster.
# Needs pip install -e ".[submitit]".
defaults:
  - submitit_local

timeout_min: 120
cpus_per_task: 1
tasks_per_node: 1
nodes: 1
