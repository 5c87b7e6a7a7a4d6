"""Count what the fuzz suite's inputs do, instead of stopping at the first failure as pytest does.

    .venv/bin/python benchmarks/fuzz_census.py [--examples 300] [--episodes 60] [--hang-s 20]

For every target of tests/test_fuzz.py it draws inputs from the same strategies and prints, per target,
the inputs tried, those that passed, those that broke the property (a foreign exception: a crash; a
multi-line or unbounded error; an episode ended as an "infrastructure" error) and those that ran past
``--hang-s`` (a hang). Runs on an older checkout too (names the suite needs but the checkout lacks get
stand-ins), so before/after figures come from one script:

    PYTHONPATH=<checkout> .venv/bin/python benchmarks/fuzz_census.py
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
from collections import Counter
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))


class Hang(Exception):
    pass


def _shims() -> None:
    """Names tests/test_fuzz.py imports that an older checkout may not have."""
    import ip_runtime.core.errors as errors
    import ip_runtime.records.episode as records

    if not hasattr(errors, "MAX_MESSAGE"):
        errors.MAX_MESSAGE = 2000
    if not hasattr(records, "INFRASTRUCTURE"):
        records.INFRASTRUCTURE = "\0never"  # before: an error was not labelled; count foreign exceptions only
    if not hasattr(records, "read_records"):
        records.read_records = lambda path: (records.EpisodeRecord.model_validate(r) for r in records.read_jsonl(path))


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

    import test_fuzz as tf

    targets = {
        "PDDL domain reader": (tf.inputs("domain"), tf.test_domain_reader, args.examples),
        "PDDL problem reader": (tf.inputs("problem"), tf.test_problem_reader, args.examples),
        "plan reader": (tf.inputs("plan"), tf.test_plan_reader, args.examples),
        "domain.yaml loader": (st.one_of(tf.inputs("yaml"), tf.yaml_documents()), tf.test_domain_yaml_loader,
                               args.examples),
        "JSONL record reader": (tf.inputs("jsonl"), tf.test_jsonl_reader, args.examples),
        "model answers (episodes)": (st.tuples(tf.answers(), st.sampled_from(
            ["no_validator", "inverse_prompt", "self_correction", "external_validator", "inverse_prompt_whole"]),
            st.booleans()), tf.test_model_answers_end_as_a_record, args.episodes),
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
