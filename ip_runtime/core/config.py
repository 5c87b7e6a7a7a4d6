"""The project's config base and the one way a composed Hydra config becomes a validated settings model.

`ip-run` (`runner.RunConfig`) and `ip-optimize` (`optimize.OptimizeConfig`) both validate through
`validated(Model, cfg)`: a typo or a bad value is an `InputError` naming the key, in one line.
"""

from __future__ import annotations

from contextvars import ContextVar
from pathlib import Path
from typing import Any, TypeVar

from omegaconf import DictConfig, OmegaConf
from pydantic import BaseModel, ConfigDict, ValidationError

from ip_runtime.core.errors import InputError

__all__ = ["Strict", "validated", "SEARCH_PATH"]

M = TypeVar("M", bound=BaseModel)

#: The config directories of the composed job beside `conf/` (Hydra's `--config-dir`): where method
#: files may come from; set while a config is validated, read when a method file is looked up.
SEARCH_PATH: ContextVar[tuple[Path, ...]] = ContextVar("ip_method_search_path", default=())


class Strict(BaseModel):
    """Unknown keys are errors and values are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True)


def _plain(cfg: DictConfig, key: str) -> Any:
    node = cfg[key]
    return OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else node


def validated(model: type[M], cfg: DictConfig | dict, drop: tuple[str, ...] = ()) -> M:
    """`model` validated from a composed config (its `hydra` node and the keys in `drop` left out)."""
    if isinstance(cfg, DictConfig):
        try:
            sources = OmegaConf.select(cfg, "hydra.runtime.config_sources", default=None) or []
            SEARCH_PATH.set(tuple(Path(x["path"]) for x in sources if x.get("schema") == "file"))
        except Exception:
            pass
        try:
            data = {k: _plain(cfg, k) for k in cfg if k != "hydra" and k not in drop}
        except Exception as exc:  # an interpolation that does not resolve
            raise InputError(f"config: {' '.join(str(exc).split())[:300]}") from None
    else:
        data = {k: v for k, v in dict(cfg).items() if k != "hydra" and k not in drop}
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = ".".join(str(x) for x in err["loc"])
        msg = "unknown key" if err["type"] == "extra_forbidden" else err["msg"].removeprefix("Value error, ")
        if loc == "method" and err["type"] == "value_error":  # the message names the method file and step
            raise InputError(msg) from None
        raise InputError(f"config: {loc}: {msg}") from None
