"""Problem generation in processes of its own: problem sets written in fresh processes are byte-identical whatever
PYTHONHASHSEED; the installed ip-generate on gripper gives distinct, non-trivial problems whose reference plans
ip-validate and unified-planning accept, takes planner overrides (Fast Downward then named in each plan file), and
refuses a bad planner kind or an unknown planner key in one line."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from support.configs import REPO_ROOT
from support.sim_helpers import up_problem, up_verdict

from ip_runtime.domains import load_domain
from ip_runtime.planning.generators import read_problem_set

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from support.cli_runner import cli

from ip_runtime.cli.validate import main as validate_main
from ip_runtime.planning.fast_downward import fd_version

REPO = REPO_ROOT

_WRITE_SETS = """
import sys
from ip_runtime.domains import load_domain
from ip_runtime.planning.generators import generate, write_problem_set
out = sys.argv[1]
for name, n in [("blocksworld", 4), ("ballmoving", 3), ("cooking", 3)]:
    d = load_domain(name)
    write_problem_set(d, generate(d, n, 6, seed=11), f"{out}/{name}")
"""

def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}

@pytest.mark.subprocess
def test_byte_identical_across_processes_and_hash_seeds(tmp_path):
    trees = []
    for hashseed in ("0", "12345"):
        out = tmp_path / f"h{hashseed}"
        env = {**os.environ, "PYTHONHASHSEED": hashseed, "LITELLM_LOCAL_MODEL_COST_MAP": "True"}
        subprocess.run([sys.executable, "-c", _WRITE_SETS, str(out)], check=True, env=env, cwd=REPO, timeout=600)
        trees.append(_tree(out))
    assert trees[0] == trees[1]
    assert len(trees[0]) == 3 * (1 + 6 * 3)


@pytest.mark.subprocess
# ----------------------------------------------------------------------------------- generate, validate
@pytest.mark.parametrize("n", [3, 4])
def test_ip_generate_gives_solvable_distinct_nontrivial_problems(n, tmp_path, capsys):
    out = tmp_path / f"g{n}"
    p = cli("ip-generate", "domain=gripper", f"n={n}", "count=20", "seed=0", f"out={out}")
    assert p.returncode == 0, p.stderr
    assert f"gripper n={n}: 20 problems" in p.stdout
    d = load_domain("gripper")
    problems = read_problem_set(d, out)
    assert len(problems) == 20
    assert len({(frozenset(q.init), q.goal_pos) for q in problems}) == 20, "problems are distinct"
    for q in problems:
        task = q.task(d)
        assert not task.is_goal(task.init) and len(q.plan) >= 3, "non-trivial"
        assert sum(a.startswith("(free ") for a in q.init) == 2 and sum(a.startswith("(robot-at ") for a in q.init) == 1
        assert validate_main([str(out / "domain.pddl"), str(out / f"{q.problem_id}.pddl"),
                              str(out / f"{q.problem_id}.plan")]) == 0
    assert capsys.readouterr().out.count("valid") == 20
    # an independent reader agrees that the reference plans solve their problems
    for q in problems[:3]:
        assert up_verdict(up_problem(d, q.pddl), list(q.plan)) == (True, None)


BIN = Path(sys.executable).parent

@pytest.mark.subprocess
def test_ip_generate_planner_overrides(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    out = subprocess.run([str(BIN / "ip-generate"), "domain=gripper", "n=3", "count=2", f"out={tmp_path / 's'}",
                          "planner.kind=fast_downward", "planner.time_limit_s=20"],
                         capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0, out.stderr
    assert f"planner: fast-downward {fd_version()} lama-first" in out.stdout
    assert (tmp_path / "s" / "p01.plan").read_text().startswith(f"; planner: fast-downward {fd_version()} lama-first")
    bad = subprocess.run([str(BIN / "ip-generate"), "planner.kind=fastest"], capture_output=True, text=True,
                         timeout=120, env=env)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "planner.kind" in bad.stderr
    unknown = subprocess.run([str(BIN / "ip-generate"), "planner.limit=3"], capture_output=True, text=True,
                             timeout=120, env=env)
    assert unknown.returncode == 2 and "unknown key 'planner.limit'" in unknown.stderr
