"""`ip_runtime.core.config`: `validated` turns a dict or a composed OmegaConf config into a `Strict` model (its
``hydra`` node and the dropped keys left out, nested nodes and interpolations resolved) and records the config
directories of the job in `SEARCH_PATH`; an unknown key, a bad value or an interpolation that does not resolve is one
`InputError` line naming the key (a method's own message kept as it is); `Strict` models are frozen."""

from __future__ import annotations

import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import contextvars
from pathlib import Path

import pytest
from omegaconf import OmegaConf
from pydantic import Field, ValidationError, field_validator

from ip_runtime.core.config import SEARCH_PATH, Strict, validated
from ip_runtime.core.errors import InputError


class Inner(Strict):
    width: int = Field(ge=1)
    kind: str = "beam"


class Method(Strict):
    name: str

    @field_validator("name")
    @classmethod
    def _known(cls, v: str) -> str:
        if v != "ip":
            raise ValueError(f"conf/method/{v}.yaml: no such method")
        return v


class Settings(Strict):
    count: int
    search: Inner
    tags: list[str] = Field(default_factory=list)
    method: Method | None = None

    @field_validator("tags")
    @classmethod
    def _short(cls, v: list[str]) -> list[str]:
        if any(len(t) > 3 for t in v):
            raise ValueError("tags are at most 3 characters")
        return v


def run_isolated(fn, *args):
    """``fn(*args)`` in a copy of the context, so that `SEARCH_PATH` set there does not leak into other tests."""
    ctx = contextvars.copy_context()
    return ctx.run(fn, *args), ctx


# -------------------------------------------------------------------------------------------- valid input
def test_a_dict_is_validated_without_its_hydra_node_and_dropped_keys():
    s = validated(Settings, {"count": 2, "search": {"width": 3}, "hydra": {"x": 1}, "workers": 4}, drop=("workers",))
    assert s == Settings(count=2, search=Inner(width=3, kind="beam"))
    assert s.model_dump() == {"count": 2, "search": {"width": 3, "kind": "beam"}, "tags": [], "method": None}


def test_a_composed_config_is_resolved_into_plain_values():
    cfg = OmegaConf.create({"count": "${search.width}", "search": {"width": 4, "kind": "dfs"}, "tags": ["a", "b"],
                            "workers": 9})
    s = validated(Settings, cfg, drop=("workers",))
    assert (s.count, s.search, s.tags) == (4, Inner(width=4, kind="dfs"), ["a", "b"])
    assert type(s.tags) is list


def test_a_validated_model_is_frozen():
    s = validated(Settings, {"count": 1, "search": {"width": 1}})
    with pytest.raises(ValidationError) as ei:
        s.count = 2  # type: ignore[misc]
    assert ei.value.errors()[0]["type"] == "frozen_instance"


def test_the_file_config_sources_of_the_job_become_the_search_path():
    cfg = OmegaConf.create({
        "count": 1, "search": {"width": 1},
        "hydra": {"runtime": {"config_sources": [
            {"path": "/work/conf", "schema": "file", "provider": "main"},
            {"path": "hydra.conf", "schema": "pkg", "provider": "hydra"},
            {"path": "/extra/conf", "schema": "file", "provider": "command-line"},
        ]}}})
    (s, ctx) = run_isolated(validated, Settings, cfg)
    assert s.count == 1
    assert ctx[SEARCH_PATH] == (Path("/work/conf"), Path("/extra/conf"))


def test_a_config_without_hydra_sources_sets_an_empty_search_path():
    cfg = OmegaConf.create({"count": 1, "search": {"width": 1}})

    def both():
        SEARCH_PATH.set((Path("/old"),))
        return validated(Settings, cfg)

    _, ctx = run_isolated(both)
    assert ctx[SEARCH_PATH] == ()
    _, ctx = run_isolated(validated, Settings, {"count": 1, "search": {"width": 1}})  # a dict: left as it was
    assert ctx[SEARCH_PATH] == ()


# -------------------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("data, message", [
    ({"count": 1, "search": {"width": 1}, "colour": "red"}, "config: colour: unknown key"),
    ({"count": 1, "search": {"width": 1, "depth": 2}}, "config: search.depth: unknown key"),
    ({"count": 1, "search": {"width": 0}}, "config: search.width: Input should be greater than or equal to 1"),
    ({"count": "many", "search": {"width": 1}},
     "config: count: Input should be a valid integer, unable to parse string as an integer"),
    ({"search": {"width": 1}}, "config: count: Field required"),
    ({"count": 1, "search": {"width": 1}, "tags": ["long"]}, "config: tags: tags are at most 3 characters"),
])
def test_a_bad_key_or_value_is_one_line_naming_it(data, message):
    for cfg in (data, OmegaConf.create(data)):
        with pytest.raises(InputError) as ei:
            run_isolated(validated, Settings, cfg)
        assert str(ei.value) == message


def test_a_bad_method_keeps_its_own_message_naming_the_file():
    with pytest.raises(InputError) as ei:
        validated(Settings, {"count": 1, "search": {"width": 1}, "method": {"name": "xx"}})
    assert str(ei.value) == "config: method.name: conf/method/xx.yaml: no such method"  # a field of it: located


def test_a_method_level_value_error_is_raised_as_it_is():
    class WithMethod(Strict):
        method: str

        @field_validator("method")
        @classmethod
        def _check(cls, v: str) -> str:
            raise ValueError(f"conf/method/{v}.yaml: step verify: unknown step")

    with pytest.raises(InputError) as ei:
        validated(WithMethod, {"method": "self_correction"})
    assert str(ei.value) == "conf/method/self_correction.yaml: step verify: unknown step"


def test_an_interpolation_that_does_not_resolve_names_it():
    cfg = OmegaConf.create({"count": "${nowhere.width}", "search": {"width": 1}})
    with pytest.raises(InputError) as ei:
        run_isolated(validated, Settings, cfg)
    assert str(ei.value) == "config: Interpolation key 'nowhere.width' not found full_key: count object_type=dict"
