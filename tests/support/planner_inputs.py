"""Inputs for the planner, Fast Downward and generator tests: `LAMPS` and `NEVER`, a domain and a problem no plan solves
(a lamp can never break); `planner(**kw)`, the default planner settings with some changed; `text`, a file's text."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from ip_runtime.planning.planner import default_planner

LAMPS = """(define (domain lamps)
  (:requirements :strips :typing)
  (:types lamp)
  (:predicates (on ?l - lamp) (broken ?l - lamp))
  (:action switch-on :parameters (?l - lamp) :precondition (and) :effect (on ?l)))
"""

NEVER = "(define (problem a) (:domain lamps) (:objects x - lamp) (:init) (:goal (and (on x) (broken x))))\n"

def planner(**kw):
    return default_planner().model_copy(update=kw)

def text(path: Path) -> str:
    return path.read_text(encoding="utf-8")
