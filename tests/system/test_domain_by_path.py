"""A domain used by path, unregistered (a renamed copy of gripper): it works through ip-generate, ip-validate and a run;
an action left out of the inverse map gets a derived one; an inverse that does not undo stops ip-generate and a run in
one line naming the file and the key, before anything is written."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest
import yaml
from support.cli_runner import cli
from support.configs import composed
from support.scripted import oracle_factory

from ip_runtime.cli.run import CONF_DIR
from ip_runtime.core.errors import InputError
from ip_runtime.domains import DOMAINS_DIR, available_domains, load_domain
from ip_runtime.planning.generators import generate
from ip_runtime.records.episode import read_jsonl
from ip_runtime.run.job import run
from ip_runtime.sim.checks import require_inverse_map


def copy_domain(tmp_path: Path, new_name: str, edit=None) -> Path:
    """domains/gripper copied to ``tmp_path/new_name`` and renamed there (PDDL and yaml); ``edit(raw)`` changes the yaml."""
    dst = tmp_path / new_name
    shutil.copytree(DOMAINS_DIR / "gripper", dst)
    pddl = dst / "domain.pddl"
    pddl.write_text(pddl.read_text().replace("(define (domain gripper)", f"(define (domain {new_name})"))
    spec = dst / "domain.yaml"
    raw = yaml.safe_load(spec.read_text())
    raw["name"] = new_name
    if edit:
        edit(raw)
    spec.write_text(yaml.safe_dump(raw, sort_keys=False))
    return dst

@pytest.mark.subprocess
# ------------------------------------------------------------------------------ a domain by path only
def test_a_renamed_copy_works_by_path_without_registration(tmp_path):
    folder = copy_domain(tmp_path, "mygripper")
    assert "mygripper" not in available_domains() and not (CONF_DIR / "domain" / "mygripper.yaml").exists()
    out = tmp_path / "set"
    p = cli("ip-generate", f"domain={folder}", "n=3", "count=3", f"out={out}")
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("mygripper n=3: 3 problems")
    v = cli("ip-validate", str(folder), str(out / "p01.pddl"), str(out / "p01.plan"))
    assert v.returncode == 0, v.stderr
    run_dir = tmp_path / "run"
    cfg = composed([f"domain.path={folder}", "method=inverse_prompt", "count=1", f"run_dir={run_dir}"])
    run(cfg, lm_factory=oracle_factory(folder))
    (rec,) = list(read_jsonl(run_dir / "episodes.jsonl"))
    assert rec["domain"] == "mygripper" and rec["success"] is True and rec["error"] is None
    assert "(define (domain mygripper)" in (run_dir / rec["domain_file"]).read_text()

@pytest.mark.subprocess
def test_an_action_without_inverse_gets_a_derived_one(tmp_path):
    # an action left out of `inverse:` is derived from the PDDL (it used to be a missing key)
    folder = copy_domain(tmp_path, "noinverse", lambda raw: raw["inverse"].pop("drop"))
    d = load_domain(folder)
    assert d.needs_derivation and "drop" not in d.inverse_entries
    p = cli("ip-generate", f"domain={folder}", "count=1", f"out={tmp_path / 'o'}")
    assert p.returncode == 0, p.stderr
    task = d.load_task(tmp_path / "o" / "p01.pddl")
    assert d.inverse_entries["drop"].kind == "derived" and d.inverse_entries["move"].kind == "given"
    assert str(d.inverse(task.parse_action("(drop ball1 room2 left)"))) == "(pick ball1 room2 left)"

def _forgetful_putback(raw: dict) -> None:
    # drops the ball back but forgets that the gripper is free again
    raw["virtual_actions"] = {"putback": {
        "parameters": ["?b - ball", "?room - room", "?g - gripper"],
        "precondition": ["(carry ?b ?g)", "(robot-at robot1 ?room)"],
        "add": ["(at ?b ?room)"], "delete": ["(carry ?b ?g)"]}}
    raw["inverse"]["pick"] = {"action": "putback", "args": [0, 1, 2]}

@pytest.mark.subprocess
@pytest.mark.parametrize("edit, key, why", [
    (_forgetful_putback, "inverse.pick", "state not restored"),
    (lambda raw: raw["inverse"]["move"].__setitem__("args", [0, 1]), "inverse.move", "not applicable"),
])
def test_an_inverse_that_does_not_undo_is_one_line_naming_file_and_key(edit, key, why, tmp_path):
    folder = copy_domain(tmp_path, "badinverse", edit)
    domain = load_domain(folder)  # well-formed: only sampling states shows the map is wrong
    with pytest.raises(InputError) as ei:
        require_inverse_map(domain, generate(domain, 3, 1, seed=0)[0].task(domain))
    msg = str(ei.value)
    assert "\n" not in msg and msg.startswith(f"{folder / 'domain.yaml'}: {key}: does not undo") and why in msg
    p = cli("ip-generate", f"domain={folder}", "count=2", f"out={tmp_path / 'o'}")
    err = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(err) == 1 and key in err[0] and str(folder) in err[0], p.stderr
    assert not (tmp_path / "o").exists(), "nothing written for a broken domain"
    cfg = composed([f"domain.path={folder}", "count=1", f"run_dir={tmp_path / 'run'}", "method=inverse_prompt"])
    with pytest.raises(InputError, match=key.replace(".", r"\.")):
        run(cfg, lm_factory=oracle_factory(folder))
