"""Input files for the validation API and ip-validate tests: the `files` fixture (a blocksworld problem and plan, and
bad ones of every kind: syntax errors, unknown actions and objects, wrong arities, unparseable and binary plans, a
problem of another domain); `_files`, a problem and a valid plan written under a path; `BW`, blocksworld's PDDL."""

from __future__ import annotations

from pathlib import Path

import pytest

from ip_runtime.domains import DOMAINS_DIR, load_domain
from ip_runtime.planning.generators import generate


# ------------------------------------------------------------------------------------------- bad input
@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    t = tmp_path_factory.mktemp("bad")
    d = load_domain("blocksworld")
    prob = d.problem_pddl("p", 2, ["(arm-empty)", "(on-table b1)", "(clear b1)", "(on-table b2)", "(clear b2)"],
                          ["(on b1 b2)"])
    f = {"dir": t}
    f["domain"] = d.pddl_path
    f["problem"] = t / "p.pddl"
    f["problem"].write_text(prob)
    f["plan"] = t / "ok.plan"
    f["plan"].write_text("(pickup b1)\n(stack b1 b2)\n")
    f["bad_problem"] = t / "bad.pddl"
    f["bad_problem"].write_text(prob.replace("  (:init", "  (:init\n    (on-table b1", 1))
    f["bad_domain"] = t / "baddomain.pddl"
    f["bad_domain"].write_text(d.pddl_path.read_text().replace(":precondition (holding ?ob)", ":precondition (holding ?ob", 1))
    f["cooking_problem"] = t / "c.pddl"
    f["cooking_problem"].write_text(generate(load_domain("cooking"), 2, 1, seed=0)[0].pddl)
    f["bad_object_problem"] = t / "o.pddl"
    f["bad_object_problem"].write_text(prob.replace("(on-table b2)", "(on-table b7)"))
    for key, text in {"unknown_action": "(pickup b1)\n(fly b1 b2)\n", "unknown_object": "(pickup b9)\n",
                      "arity": "(pickup b1 b2)\n", "unparseable": "(pickup b1)\npickup b2\n",
                      "nested": "(stack (b1) b2)\n", "two_on_a_line": "(pickup b1) (stack b1 b2)\n",
                      "binary": None}.items():
        f[key] = t / f"{key}.plan"
        if text is None:
            f[key].write_bytes(b"\xff\xfe(pickup b1)\x00\n")
        else:
            f[key].write_text(text)
    return f

def _files(tmp_path):
    d = load_domain("blocksworld")
    prob = tmp_path / "p.pddl"
    prob.write_text(d.problem_pddl("p", 2, ["(arm-empty)", "(on-table b1)", "(clear b1)", "(on-table b2)",
                                            "(clear b2)"], ["(on b1 b2)"]))
    good = tmp_path / "good.plan"
    good.write_text("(pickup b1)\n(stack b1 b2)\n")
    return d, prob, good

# -------------------------------------------------------------------------------------- parse errors
BW = (DOMAINS_DIR / "blocksworld" / "domain.pddl").read_text()
