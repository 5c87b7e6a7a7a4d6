"""Property-based fuzzing of every reader of outside input: any bytes give a result or the project's own
one-line error (`InputError`), never another exception.

Targets: the PDDL domain and problem readers, the plan reader, the domain.yaml loader, the JSONL record
reader (and the report's loader on top of it), and the model's answers as the runner reads them (a whole
episode with a scripted model that answers garbage must end as one record, not as a crash).

Inputs are random bytes, random text, and mutations of the real files (bytes flipped, cut, repeated,
tokens swapped), which get much further into each parser than noise does. Run time is bounded by a
Hypothesis profile: ``ci`` (the default: few examples, derandomised, no example database) keeps the
suite fast; ``IP_FUZZ_PROFILE=long`` tries thousands of inputs per target.

    IP_FUZZ_PROFILE=long .venv/bin/python -m pytest tests/test_fuzz.py -q --hypothesis-show-statistics
"""

from __future__ import annotations

import itertools
import json
import os
import tempfile
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from ip_runtime.domains import DOMAINS_DIR, _load, load_domain
from ip_runtime.core.errors import MAX_MESSAGE, InputError
from ip_runtime.planning.generators import generate
from ip_runtime.sim.plans import read_plan
from ip_runtime.records.episode import INFRASTRUCTURE, append_jsonl, read_jsonl, read_records
from ip_runtime.sim.model import DomainModel, ProblemModel

# ci: no shrinking either, so that a failure costs no more time than a pass (the example is printed as found)
settings.register_profile("ci", max_examples=40, deadline=None, derandomize=True, database=None,
                          phases=[Phase.explicit, Phase.generate],
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
settings.register_profile("long", max_examples=2000, deadline=None, database=None,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
settings.load_profile(os.environ.get("IP_FUZZ_PROFILE", "ci"))

SCRATCH = Path(tempfile.mkdtemp(prefix="ip-fuzz-"))
BW = DOMAINS_DIR / "blocksworld"
COOKING = DOMAINS_DIR / "cooking"
SEEDS = {
    "domain": [(BW / "domain.pddl").read_bytes(), (COOKING / "domain.pddl").read_bytes()],
    "yaml": [(BW / "domain.yaml").read_bytes(), (COOKING / "domain.yaml").read_bytes()],
}
_domain = load_domain("blocksworld")
_problem = generate(_domain, 3, 1, 0)[0]
_task = _problem.task(_domain)
SEEDS["problem"] = [_problem.pddl.encode()]
SEEDS["plan"] = ["".join(f"{a}\n" for a in _problem.plan).encode(), b"; comment\n(pickup b1)\n(stack b1 b2)\n"]
TOKENS = [b"(", b")", b" ", b"\n", b"-", b"?x", b":action", b":parameters", b":precondition", b":effect",
          b"(and", b"(not", b"(define", b":requirements", b":strips", b":typing", b"block", b"b1", b"\xff",
          b"\xc3", b"\x00", b";", b"\"", b"{", b"}", b"[", b"]", b":", b"'", b"&", b"*", b"!!python/object",
          b"\xe2\x82", b"\\u0000", "é".encode(), b"9" * 30]


def _one_line(exc: InputError) -> None:
    text = str(exc)
    assert "\n" not in text and len(text) <= MAX_MESSAGE + 300, text[:500]


@st.composite
def mutated(draw, seeds: list[bytes]) -> bytes:
    data = bytearray(draw(st.sampled_from(seeds)))
    for _ in range(draw(st.integers(1, 6))):
        if not data:
            break
        i = draw(st.integers(0, len(data) - 1))
        op = draw(st.sampled_from(["flip", "cut", "insert", "delete", "repeat", "truncate"]))
        if op == "flip":
            data[i] = draw(st.integers(0, 255))
        elif op == "cut":
            del data[i : i + draw(st.integers(1, 64))]
        elif op == "insert":
            data[i:i] = draw(st.sampled_from(TOKENS))
        elif op == "delete":
            del data[i]
        elif op == "repeat":
            j = min(len(data), i + draw(st.integers(1, 40)))
            data[i:i] = data[i:j] * draw(st.integers(1, 4))
        else:
            del data[i:]
    return bytes(data)


def inputs(kind: str) -> st.SearchStrategy[bytes]:
    return st.one_of(
        mutated(SEEDS[kind]),
        st.binary(max_size=600),
        st.text(max_size=600).map(lambda s: s.encode("utf-8")),
        st.lists(st.sampled_from(TOKENS), max_size=80).map(b"".join),
    )


def _file(name: str, data: bytes) -> Path:
    d = Path(tempfile.mkdtemp(dir=SCRATCH))
    p = d / name
    p.write_bytes(data)
    return p


# ---------------------------------------------------------------------------------------- PDDL readers
@given(inputs("domain"))
def test_domain_reader(data: bytes) -> None:
    try:
        model = DomainModel.load(_file("domain.pddl", data))
    except InputError as exc:
        _one_line(exc)
    else:
        assert model.name


@given(inputs("problem"))
def test_problem_reader(data: bytes) -> None:
    try:
        task = _domain.task(ProblemModel.load(_file("p01.pddl", data)))
    except InputError as exc:
        _one_line(exc)
    else:
        assert task.init is not None


@given(inputs("plan"))
def test_plan_reader(data: bytes) -> None:
    try:
        plan = read_plan(_task, _file("p01.plan", data))
    except InputError as exc:
        _one_line(exc)
    else:
        assert all(a.name in _task.domain.schemas for a in plan)


# -------------------------------------------------------------------------------------- domain.yaml
_yaml_values = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(), st.floats(allow_nan=True), st.text(max_size=20)),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=10), inner, max_size=4)),
    max_leaves=12,
)


@st.composite
def yaml_documents(draw) -> bytes:
    """The real spec with one key's value replaced by anything YAML can hold."""
    import yaml

    spec = yaml.safe_load(SEEDS["yaml"][0])
    path = []
    node = spec
    while isinstance(node, (dict, list)) and node and draw(st.booleans()):
        key = draw(st.sampled_from(sorted(node) if isinstance(node, dict) else range(len(node))))
        path.append(key)
        node = node[key]
    value = draw(_yaml_values)
    if not path:
        return yaml.safe_dump(value).encode()
    target = spec
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return yaml.safe_dump(spec, allow_unicode=True).encode()


@given(st.one_of(inputs("yaml"), yaml_documents()))
def test_domain_yaml_loader(data: bytes) -> None:
    path = _file("domain.yaml", data)
    (path.parent / "domain.pddl").write_bytes(SEEDS["domain"][0])
    (path.parent / "demos.yaml").write_bytes((BW / "demos.yaml").read_bytes())
    try:
        domain = _load.__wrapped__(path)  # uncached: every example is a new file
    except InputError as exc:
        _one_line(exc)
    else:
        assert domain.name


# ---------------------------------------------------------------------------------------- JSONL records
def _record_lines() -> list[bytes]:
    from ip_runtime.records.episode import EpisodeRecord

    rec = EpisodeRecord(domain="blocksworld", n=3, problem_id="p01", seed=0, method="no_validator", model="m",
                        success=False, validator_accepted=None, attempts=1, plan=["(pickup b1)"], key="k")
    line = rec.model_dump_json().encode() + b"\n"
    return [line, line.replace(b"p01", b"p02"), line.replace(b'"k"', "\"caf\u00e9\"".encode())]


SEEDS["jsonl"] = [b"".join(_record_lines())]


@given(inputs("jsonl"))
def test_jsonl_reader(data: bytes) -> None:
    from ip_runtime.report.tables import load_records

    path = _file("episodes.jsonl", data)
    objs = list(read_jsonl(path))
    assert all(isinstance(o, dict) for o in objs)
    records = list(read_records(path))
    assert len(records) <= len(objs)
    try:
        loaded = load_records([path.parent])
    except InputError as exc:
        _one_line(exc)
    else:
        assert 1 <= len(loaded) <= len(records)
    append_jsonl(path, json.loads(_record_lines()[1]))  # appending after any junk leaves a readable record
    assert [r.problem_id for r in read_records(path)][-1] == "p02"


# ------------------------------------------------------------------------------------ model answers
_CFG: dict | None = None


def _run_config() -> dict:
    global _CFG
    if _CFG is None:
        from omegaconf import OmegaConf

        from support.configs import composed

        cfg = composed(["count=1", "cache=false", "progress=false", "max_refinements=1", "translation_attempts=1",
                        "max_steps=4"])
        _CFG = {k: v for k, v in OmegaConf.to_container(cfg, resolve=True).items() if k != "hydra"}
    return _CFG


_junk = st.one_of(
    st.text(max_size=40), st.integers(), st.none(), st.booleans(), st.floats(allow_nan=True),
    st.lists(st.text(max_size=20), max_size=4), st.dictionaries(st.text(max_size=5), st.text(max_size=5), max_size=2),
    st.sampled_from(["(pickup b1)", "(done)", "(stack b1 b1)", "(pickup)", "((", "(on b1 b2)", "(not (clear b1))",
                     "\ud800", "(pick\u0000up b1)", "x" * 5000, "(unstack b2 b1 b3)", "(pickup B1)"]),
)


@st.composite
def answers(draw) -> list:
    """How the model answers each call, in order: right, garbled, truncated, or wrong in its fields."""
    return draw(st.lists(st.one_of(
        st.just(("oracle", None)),
        st.tuples(st.just("text"), st.one_of(st.text(max_size=200), st.binary(max_size=100).map(
            lambda b: b.decode("utf-8", "surrogateescape")))),
        st.tuples(st.just("truncate"), st.integers(0, 200)),
        st.tuples(st.just("field"), _junk),
        st.tuples(st.just("drop"), st.integers(0, 5)),
        st.tuples(st.just("escape"), st.sampled_from(['"\\ud800"', '"\\u0000"', "1e999", "NaN", "[[[[[[[[[[]]]]]]]]]]"])),
    ), min_size=1, max_size=12))


def _garble(answer: dict, how: tuple, salt: int):
    mode, arg = how
    if mode == "oracle":
        return answer
    if mode == "text":
        return arg
    text = json.dumps(answer)
    if mode == "truncate":
        return text[: arg % (len(text) + 1)]
    keys = sorted(answer)
    if not keys:
        return text
    key = keys[salt % len(keys)]
    if mode == "field":
        return {**answer, key: arg}
    if mode == "drop":
        return {k: v for k, v in answer.items() if k != keys[arg % len(keys)]}
    return text.replace(json.dumps(answer[key]), arg, 1)  # escape: raw JSON text the decoder must survive


# a whole episode per example (up to 40 model calls through DSPy): a third of the profile's examples
@settings(max_examples=max(12, settings.default.max_examples // 3))
@given(answers(), st.sampled_from(["no_validator", "inverse_prompt", "self_correction", "external_validator",
                                   "inverse_prompt_whole"]), st.booleans())
def test_model_answers_end_as_a_record(plan: list, method: str, translate: bool) -> None:
    from ip_runtime.run.job import run
    from support.configs import composed
    from support.scripted import Oracle, scripted_lm

    oracle = Oracle(_domain, {_problem.text: _task})
    counter = itertools.count()

    def answer(step, inputs):
        i = next(counter)
        try:
            right = oracle(step, inputs)
        except Exception:  # the oracle cannot follow garbage the loop accepted: answer garbage too
            right = {"reason": "?"}
        return _garble(right, plan[i % len(plan)], i)

    run_dir = Path(tempfile.mkdtemp(dir=SCRATCH))
    cfg = {**_run_config(), "run_dir": str(run_dir), "translate": translate}
    cfg["method"] = {**cfg["method"]}
    from omegaconf import OmegaConf

    cfg["method"] = OmegaConf.to_container(composed([f"method={method}"]).method, resolve=True)
    summary = run(cfg, lm_factory=lambda writer: scripted_lm(answer, writer)[0])
    assert summary.done == 1
    (rec,) = list(read_records(run_dir / "episodes.jsonl"))
    assert not (rec.error or "").startswith(INFRASTRUCTURE), rec.error  # an answer is never a crash
    assert len(rec.error or "") <= 2000


@pytest.fixture(autouse=True, scope="module")
def _cleanup():
    yield
    import shutil

    shutil.rmtree(SCRATCH, ignore_errors=True)
