"""Prompt optimisation of one reasoning step against the simulator's ground truth (``ip-optimize``).

- `build_examples(domain, problems, step, per_problem, seed)`: labelled `dspy.Example`s of a step.
- `StepMetric(domain, n, step)`: the simulator's score of an answer (GEPA's five-argument form too).
- `optimize(cfg)`: build train/dev, score, run BootstrapFewShot / GEPA / MIPROv2, save the program.

A saved program is loaded by a method's ``programs: {step: file.json}`` (see docs/optimize.md).
"""

from ip_runtime.optimize.job import OptimizeConfig, OptimizeResult, StepProgram, evaluate, format_result, optimize, settings_from
from ip_runtime.optimize.metrics import StepMetric
from ip_runtime.optimize.trainset import STEPS, build_examples, resolve_step

__all__ = [
    "STEPS",
    "OptimizeConfig",
    "OptimizeResult",
    "StepMetric",
    "StepProgram",
    "build_examples",
    "evaluate",
    "format_result",
    "optimize",
    "resolve_step",
    "settings_from",
]
