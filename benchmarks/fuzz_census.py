"""Count what the fuzz suite's inputs do, instead of stopping at the first failure as pytest does.

    .venv/bin/python benchmarks/fuzz_census.py [--examples 300] [--episodes 60] [--hang-s 20]

For every fuzz target of the suite (the PDDL readers' in tests/ip_runtime/sim/test_models.py and
tests/ip_runtime/sim/test_plans.py, domain.yaml's in tests/ip_runtime/test_domains.py, the JSONL reader's in
tests/ip_runtime/records/test_episode.py, the model answers' in tests/pipelines/test_program.py; strategies in
tests/support/fuzzing.py) it draws inputs from the same strategies and prints, per target,
the inputs tried, those that passed, those that broke the property (a foreign exception: a crash; a
multi-line or unbounded error; an episode ended as an "infrastructure" error) and those that ran past
``--hang-s`` (a hang). Runs on an older checkout too (names the suite needs but the checkout lacks get
stand-ins), so before/after figures come from one script:

    PYTHONPATH=<checkout> .venv/bin/python benchmarks/fuzz_census.py
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import signal
import sys
from collections import Counter
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
HERE = Path(__file__).resolve().parent
TESTS = HERE.parent / "tests"
sys.path.insert(0, str(TESTS))


class Hang(Exception):
    pass


def _shims() -> None:
    """Names the fuzz targets import that an older checkout may not have."""
    import ip_runtime.core.errors as errors
    import ip_runtime.records.episode as records

    if not hasattr(errors, "MAX_MESSAGE"):
        errors.MAX_MESSAGE = 2000
    if not hasattr(records, "INFRASTRUCTURE"):
        records.INFRASTRUCTURE = "\0never"  # before: an error was not labelled; count foreign exceptions only
    if not hasattr(records, "read_records"):
        records.read_records = lambda path: (records.EpisodeRecord.model_validate(r) for r in records.read_jsonl(path))


def _test_module(relpath: str):
    """A test module of tests/, loaded from its file (test modules are not importable by name: importlib mode)."""
    path = TESTS / relpath
    name = "fuzz_census_" + relpath.removesuffix(".py").replace("/", "_")
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--examples", type=int, default=300, help="inputs per reader target")
    ap.add_argument("--episodes", type=int, default=60, help="inputs (whole episodes) for the model-answer target")
    ap.add_argument("--hang-s", type=float, default=20.0)
    args = ap.parse_args()
    os.environ["IP_FUZZ_PROFILE"] = "ci"
    _shims()
    import logging

    logging.disable(logging.CRITICAL)
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import strategies as st

    from support.fuzzing import inputs

    models = _test_module("ip_runtime/sim/test_models.py")
    plans = _test_module("ip_runtime/sim/test_plans.py")
    domains = _test_module("ip_runtime/test_domains.py")
    records = _test_module("ip_runtime/records/test_episode.py")
    program = _test_module("pipelines/test_program.py")

    targets = {
        "PDDL domain reader": (inputs("domain"), models.test_domain_reader, args.examples),
        "PDDL problem reader": (inputs("problem"), models.test_problem_reader, args.examples),
        "plan reader": (inputs("plan"), plans.test_plan_reader, args.examples),
        "domain.yaml loader": (st.one_of(inputs("yaml"), domains.yaml_documents()), domains.test_domain_yaml_loader,
                               args.examples),
        "JSONL record reader": (inputs("jsonl"), records.test_jsonl_reader, args.examples),
        "model answers (episodes)": (st.tuples(program.answers(), st.sampled_from(
            ["no_validator", "inverse_prompt", "self_correction", "external_validator", "inverse_prompt_whole"]),
            st.booleans()), program.test_model_answers_end_as_a_record, args.episodes),
    }

    def on_alarm(signum, frame):
        raise Hang()

    signal.signal(signal.SIGALRM, on_alarm)
    total = Counter()
    print(f"{'target':<26} {'tried':>6} {'passed':>6} {'broke':>6} {'hangs':>6}  what broke")
    for name, (strategy, test, count) in targets.items():
        inner = test.hypothesis.inner_test
        tally: Counter = Counter()
        kinds: Counter = Counter()

        @settings(max_examples=count, deadline=None, database=None, phases=[Phase.generate], derandomize=True,
                  suppress_health_check=list(HealthCheck))
        @given(strategy)
        def probe(x) -> None:
            tally["tried"] += 1
            signal.setitimer(signal.ITIMER_REAL, args.hang_s)
            try:
                inner(*x) if isinstance(x, tuple) else inner(x)
                tally["passed"] += 1
            except Hang:
                tally["hangs"] += 1
            except AssertionError as exc:
                tally["broke"] += 1
                kinds["property: " + " ".join(str(exc).split())[:60]] += 1
            except Exception as exc:  # a crash
                tally["broke"] += 1
                kinds[type(exc).__name__] += 1
            finally:
                signal.setitimer(signal.ITIMER_REAL, 0)

        probe()
        total.update(tally)
        what = ", ".join(f"{k} x{v}" for k, v in kinds.most_common(3))
        print(f"{name:<26} {tally['tried']:>6} {tally['passed']:>6} {tally['broke']:>6} {tally['hangs']:>6}  {what}",
              flush=True)
    print(json.dumps(dict(total)))


if __name__ == "__main__":
    main()
