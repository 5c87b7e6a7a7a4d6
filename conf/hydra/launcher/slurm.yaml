# @package hydra.launcher
# ip-run -m experiment=paper hydra/launcher=slurm hydra.launcher.partition=<partition>
# Each sweep job (one domain × N × method cell) becomes one Slurm array task, via Hydra's Submitit
# launcher: pip install -e ".[submitit]". Resumable runs make requeueing safe: a job requeued after a
# timeout or preemption reruns into its own directory and skips the episodes it already finished.
defaults:
  - submitit_slurm

timeout_min: 240          # 20 cases × up to 10 refinements against a hosted model
cpus_per_task: 2          # the episode pool is I/O-bound for hosted/served models; raise for lm=embedded
mem_gb: 4
tasks_per_node: 1
nodes: 1
partition: null
account: null
max_num_timeout: 3        # requeue up to 3 times on timeout: the run resumes where it stopped
array_parallelism: 24     # the paper grid has 3 domains × 2 N × 4 methods = 24 cells
setup:                    # shell lines run in the batch script before srun (activate the environment)
  - export LITELLM_LOCAL_MODEL_COST_MAP=True
