"""Sweeps run through the launchers for real (joblib, Submitit's local executor, and Ray Jobs submitted by
docs/experiments.md's own shell block to a private head on 127.0.0.1): they complete and ip-report tables them; a job
killed mid-run makes the sweep exit 3 in one line, and rerunning the same command completes it without touching the
bytes already written. The jobs run on a loopback endpoint or the synthetic model, offline and instant."""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from collections import Counter
from pathlib import Path

import pytest
import yaml
from support.configs import REPO_ROOT
from support.experiments import exp
from support.loopback import LoopbackLLM
from support.netutil import NO_LOOPBACK, loopback_ok

from ip_runtime.records.episode import read_jsonl

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")


BIN = Path(sys.executable).parent

@pytest.mark.subprocess
def test_joblib_multirun_then_report(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    env = {**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True"}
    with LoopbackLLM(delay_s=0.0, max_requests=2000, lifetime_s=300) as srv:
        proc = subprocess.run(
            [str(BIN / "ip-run"), "-m", exp("smoke"), "hydra/launcher=joblib", "hydra.launcher.n_jobs=2",
             "lm=vllm", f"lm.api_base={srv.api_base}", "lm.num_retries=0", "cache=false", "progress=false",
             "translate=false", f"hydra.sweep.dir={sweep}"],
            capture_output=True, text=True, timeout=300, env=env, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    files = sorted(sweep.rglob("episodes.jsonl"))
    cells = {f.parent.relative_to(sweep).as_posix() for f in files}
    assert cells == {"blocksworld-n3/no_validator", "blocksworld-n3/inverse_prompt",
                     "ballmoving-n3/no_validator", "ballmoving-n3/inverse_prompt"}
    assert all(len(list(read_jsonl(f))) == 1 for f in files)

    out = tmp_path / "report"
    rep = subprocess.run([str(BIN / "ip-report"), str(sweep), "--out", str(out), "-q"],
                         capture_output=True, text=True, timeout=600, env=env)
    assert rep.returncode == 0, rep.stderr
    for name in ("report.md", "table1.csv", "table2.csv", "steps.csv", "cost.csv"):
        assert (out / name).is_file()
    assert (out / "attempts.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (out / "report.md").read_text()
    assert "ballmoving N=3" in md and "blocksworld N=3" in md and "InversePrompt" in md


REPO = REPO_ROOT

ENV = {**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True", "PYTHONPATH": str(REPO),
       "PATH": f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}"}

METHODS = ("no_validator", "inverse_prompt")

COUNT = 2  # episodes per job: the killed job has written one and not the other

SLICE_S = 0.02

# The model of every job: the synthetic model (conf/lm/synthetic.yaml), a real model config that erring
# claimed states make re-plan now and then, so that the records are not all alike; instant, offline.
MODEL_ARGS = ["lm=synthetic", "lm.errors.state=0.3", "cache=false", "progress=false"]

MODEL_LABEL = "synthetic("

def complete_lines(path: Path) -> int:
    return path.read_bytes().count(b"\n") if path.is_file() else 0

def records(path: Path) -> list[dict]:
    """The whole records of an episodes.jsonl (a torn last line, left by a kill, is not one)."""
    out = []
    for line in path.read_bytes().split(b"\n"):
        try:
            out.append(json.loads(line))
        except ValueError:
            continue
    return out

def end_processes(find) -> list[int]:
    """SIGTERM what `find()` lists, then SIGKILL what is left; return what outlived both."""
    for sig, grace_s in ((signal.SIGTERM, 5), (signal.SIGKILL, 15)):
        for pid in find():
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + grace_s
        while find() and time.monotonic() < deadline:
            time.sleep(0.2)
    return find()

def kill_mid_run(run_dir: Path, planned: int, proc: subprocess.Popen | None = None, timeout_s: float = 600) -> int:
    """SIGKILL the ``ip-run`` process that owns `run_dir` once it has written at least one of its `planned`
    records and not all; return how many it had written. The owner is the PID in ``.ip-run.lock``."""
    lock = run_dir / ".ip-run.lock"
    deadline = time.monotonic() + timeout_s
    while not (lock.is_file() and lock.read_text().strip().isdigit()):
        assert proc is None or proc.poll() is None, f"the launch ended before {run_dir} was started"
        assert time.monotonic() < deadline, f"no process took {run_dir} in {timeout_s:.0f} s"
        time.sleep(0.005)
    pid = int(lock.read_text())
    episodes = run_dir / "episodes.jsonl"
    try:
        os.kill(pid, signal.SIGSTOP)
        while complete_lines(episodes) == 0:
            assert time.monotonic() < deadline, f"{run_dir}: no record in {timeout_s:.0f} s"
            os.kill(pid, signal.SIGCONT)
            time.sleep(SLICE_S)
            os.kill(pid, signal.SIGSTOP)
        written = complete_lines(episodes)
        assert written < planned, f"{run_dir}: all {planned} records were written within one slice: raise COUNT"
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pytest.fail(f"{run_dir}: its process {pid} ended before the test could stop it mid-run")
    finally:
        try:
            os.kill(pid, signal.SIGKILL)  # never leave it stopped
        except ProcessLookupError:
            pass
    return written

def check_cell(run_dir: Path, method: str, model: str) -> list[dict]:
    recs = records(run_dir / "episodes.jsonl")
    ids = Counter(r["problem_id"] for r in recs)
    assert sorted(ids) == [f"p{i:02d}" for i in range(1, COUNT + 1)] and set(ids.values()) == {1}, (run_dir, ids)
    assert {r["method"] for r in recs} == {method} and len({r["model"] for r in recs}) == 1
    assert recs[0]["model"].startswith(model), recs[0]["model"]
    assert all(r["error"] is None for r in recs), [r["error"] for r in recs]
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["planned"] == COUNT and summary["not_started"] == 0, summary
    return recs

def check_report(folder: Path, cells: dict[str, list[dict]]) -> None:
    """`ip-report` over the whole folder: Table I holds each method's episodes and successes, as
    counted from the records themselves."""
    proc = subprocess.run([str(BIN / "ip-report"), "-q", str(folder)], env=ENV, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = [r for r in csv.DictReader((folder / "table1.csv").open()) if r["scenario"] != "Average"]
    assert rows and all(r["model"].startswith(MODEL_LABEL) for r in rows), rows
    got = {r["method"]: (int(r["M"]), int(r["successes"])) for r in rows}
    want = {m: (len(recs), sum(bool(r["success"]) for r in recs)) for m, recs in cells.items()}
    assert got == want

def sweep_jobs(sweep: Path) -> list[int]:
    """The live processes of a local sweep's jobs: each Submitit job's controller (its job id is its PID)
    and the process of every job (the PID in its run directory's lock; a joblib worker ends with its pool)."""
    pids = [int(d.name) for d in (sweep / ".submitit").glob("*") if d.name.isdigit()]
    pids += [int(f.read_text()) for f in sweep.glob("*/.ip-run.lock") if f.read_text().strip().isdigit()]
    live = []
    for pid in pids:
        try:
            if any(w in Path(f"/proc/{pid}/cmdline").read_text(errors="replace") for w in ("submitit", "loky")):
                live.append(pid)
        except OSError:
            continue
    return live

def sweep_killed_and_rerun(sweep: Path, launcher: list[str]) -> tuple[dict[str, list[dict]], dict[str, bytes]]:
    """Launch a sweep of METHODS, kill the last job in the middle of its run, check the one-line exit 3, run
    the same command again and check that it kept every byte and completed every job. Returns the records and
    the bytes of episodes.jsonl before the rerun, by method."""
    argv = [str(BIN / "ip-run"), "-m", *MODEL_ARGS, f"method={','.join(METHODS)}", f"count={COUNT}", *launcher,
            f"hydra.sweep.dir={sweep}"]
    proc = subprocess.Popen(argv, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        killed = kill_mid_run(sweep / str(len(METHODS) - 1), COUNT, proc)
        out, err = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
            end_processes(lambda: sweep_jobs(sweep))
    assert proc.returncode == 3, err[-3000:]
    last = err.strip().splitlines()[-1]
    assert last.startswith("ip-run: error: a sweep job ended without finishing") and "Traceback" not in err, err[-3000:]
    files = {m: sweep / str(i) / "episodes.jsonl" for i, m in enumerate(METHODS)}
    before = {m: f.read_bytes() if f.is_file() else b"" for m, f in files.items()}
    assert before[METHODS[-1]].count(b"\n") == killed >= 1

    proc = subprocess.run(argv, env=ENV, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    cells = {}
    for i, m in enumerate(METHODS):
        assert files[m].read_bytes().startswith(before[m]), f"{files[m]}: a record written before the kill changed"
        cells[m] = check_cell(sweep / str(i), m, MODEL_LABEL)
    return cells, before

@pytest.mark.subprocess
@pytest.mark.skipif(importlib.util.find_spec("hydra_plugins.hydra_submitit_launcher") is None,
                    reason='needs the Submitit launcher: pip install -e ".[submitit]"')
def test_submitit_local_sweep_one_process_per_job_resumes_a_killed_job(tmp_path):
    sweep = tmp_path / "sweep"
    # the last job is killed: Submitit's launcher waits for the jobs in order, so the others have ended
    cells, before = sweep_killed_and_rerun(sweep, ["hydra/launcher=submitit_workstation"])
    for i, m in enumerate(METHODS[:-1]):
        assert (sweep / str(i) / "episodes.jsonl").read_bytes() == before[m], f"job {i}: the rerun added to a finished job"

    # Slurm's layout: every job ran in a process of its own, with its logs under .submitit/<job id>
    ids = [str(yaml.safe_load((sweep / str(i) / ".hydra" / "hydra.yaml").read_text())["hydra"]["job"]["id"])
           for i in range(len(METHODS))]
    assert len(set(ids)) == len(METHODS) and all(i.isdigit() for i in ids), ids
    assert all(list((sweep / ".submitit" / i).glob(f"{i}_0_log.err")) for i in ids), sorted((sweep / ".submitit").iterdir())
    check_report(sweep, cells)

@pytest.mark.subprocess
def test_joblib_sweep_resumes_a_killed_job(tmp_path):
    """The installed local launcher: a killed worker ends the jobs running beside it too (joblib gives up
    the whole pool), and the same command completes them all."""
    sweep = tmp_path / "sweep"
    cells, _ = sweep_killed_and_rerun(sweep, ["hydra/launcher=joblib", f"hydra.launcher.n_jobs={len(METHODS)}"])
    check_report(sweep, cells)

def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]

def docs_ray_block() -> str:
    """The one shell block of docs/experiments.md that submits a campaign to Ray."""
    text = (REPO / "docs" / "experiments.md").read_text(encoding="utf-8")
    blocks = [b for b in re.findall(r"```bash\n(.*?)```", text, re.S) if "ray job submit" in b and "for " in b]
    assert len(blocks) == 1, "docs/experiments.md should hold one block of `ray job submit` commands"
    return blocks[0]

def head_processes(sid: int, temp: Path) -> list[int]:
    """The live (not zombie) processes of a Ray head: those of its session `sid`, and the jobs' entrypoints,
    which Ray starts in sessions of their own, in a working directory under the head's `temp`."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            fields = stat[stat.rindex(")") + 2:].split()
            if fields[0] == "Z":
                continue
            if int(fields[3]) == sid or str(temp) in os.readlink(d / "cwd"):
                out.append(int(d.name))
        except (OSError, ValueError):
            continue
    return out

@pytest.fixture
def ray_head(tmp_path):
    """A Ray head of this test's own: 127.0.0.1 only (Ray binds a head to the machine's outward address
    unless it is told it is no cluster: RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0), a token of its own (Ray asks
    for one), its own temporary folder, in a session of its own. It is stopped by ending that session's
    processes, by their ids: `ray stop` would end every Ray of this user on the machine."""
    temp = Path(tempfile.mkdtemp(prefix="ipray", dir="/tmp"))  # short: Ray's socket paths must fit 107 bytes
    token = temp / "auth_token"
    token.write_text(secrets.token_hex(32))
    token.chmod(0o600)
    env = {**ENV, "RAY_AUTH_TOKEN_PATH": str(token), "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
    dashboard = free_port()
    ports = {"--port": free_port(), "--dashboard-port": dashboard, "--ray-client-server-port": free_port(),
             "--dashboard-agent-listen-port": free_port(), "--dashboard-agent-grpc-port": free_port(),
             "--metrics-export-port": free_port(), "--runtime-env-agent-port": free_port()}
    argv = [str(BIN / "ray"), "start", "--head", "--node-ip-address=127.0.0.1", "--dashboard-host=127.0.0.1",
            "--num-cpus=2", "--disable-usage-stats", f"--temp-dir={temp}", *(f"{k}={v}" for k, v in ports.items())]
    start = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                             start_new_session=True)
    try:
        out, _ = start.communicate(timeout=300)
        assert start.returncode == 0, out[-3000:]
        yield f"http://127.0.0.1:{dashboard}", env
    finally:
        if start.poll() is None:
            start.kill()
        left = end_processes(lambda: head_processes(start.pid, temp))
        shutil.rmtree(temp, ignore_errors=True)
        assert not left, f"Ray processes left running: {left}"

def ray_jobs(address: str, env: dict) -> list[dict]:
    token = Path(env["RAY_AUTH_TOKEN_PATH"]).read_text().strip()
    req = urllib.request.Request(f"{address}/api/jobs/", headers={"Authorization": f"Bearer {token}"})
    with urllib.request.urlopen(req, timeout=30) as resp:
        return json.loads(resp.read())

def wait_jobs(address: str, env: dict, n: int, timeout_s: float = 900) -> list[dict]:
    deadline = time.monotonic() + timeout_s
    while True:
        jobs = ray_jobs(address, env)
        if len(jobs) >= n and all(j["status"] in ("SUCCEEDED", "FAILED", "STOPPED") for j in jobs):
            return jobs
        assert time.monotonic() < deadline, [(j["submission_id"], j["status"]) for j in jobs]
        time.sleep(1)

@pytest.mark.subprocess
@pytest.mark.skipif(importlib.util.find_spec("ray") is None or not (BIN / "ray").is_file(),
                    reason='needs Ray: pip install "ray[default]>=2.9,<3" (or pip install -e ".[ray]")')
@pytest.mark.skipif(not loopback_ok(), reason=NO_LOOPBACK)
def test_ray_jobs_campaign_from_the_docs_resumes_a_killed_job(ray_head, tmp_path):
    address, env = ray_head
    out = tmp_path / "campaign"
    block = docs_ray_block()
    assert "--address $ADDRESS" in block and "--working-dir ." in block and "-- \\\n" in block
    settings = {"ADDRESS": address, "OUT": str(out), "ARGS": " ".join([*MODEL_ARGS, f"count={COUNT}"]),
                "DOMAINS": "blocksworld", "NS": "3", "METHODS": " ".join(METHODS), "RUNTIME_ENV": "{}"}

    def submit() -> None:
        proc = subprocess.run(["bash", "-euo", "pipefail", "-c", block], cwd=REPO, env={**env, **settings},
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
        assert len(re.findall(r"Job '(raysubmit_\w+)' submitted successfully", proc.stdout + proc.stderr)) == len(METHODS)

    cell = {m: out / "blocksworld-n3" / m for m in METHODS}
    submit()
    killed = kill_mid_run(cell[METHODS[-1]], COUNT)
    jobs = wait_jobs(address, env, len(METHODS))
    assert sorted(j["status"] for j in jobs) == ["FAILED", "SUCCEEDED"], [(j["entrypoint"], j["status"]) for j in jobs]
    before = {m: (cell[m] / "episodes.jsonl").read_bytes() for m in METHODS}
    assert before[METHODS[-1]].count(b"\n") == killed >= 1

    submit()  # the same commands again: the finished cell adds nothing, the killed one its missing records
    jobs = wait_jobs(address, env, 2 * len(METHODS))
    assert Counter(j["status"] for j in jobs) == {"SUCCEEDED": len(METHODS) + 1, "FAILED": 1}
    cells = {}
    for m in METHODS:
        after = (cell[m] / "episodes.jsonl").read_bytes()
        assert after.startswith(before[m]), f"{cell[m]}: a record written before the kill changed"
        cells[m] = check_cell(cell[m], m, MODEL_LABEL)
    assert (cell[METHODS[0]] / "episodes.jsonl").read_bytes() == before[METHODS[0]]
    # the docs' way to follow a campaign lists every job
    listed = subprocess.run([str(BIN / "ray"), "job", "list", "--address", address], env=env, capture_output=True,
                            text=True, timeout=300)
    assert listed.returncode == 0 and all(j["submission_id"] in listed.stdout for j in jobs), listed.stderr[-2000:]
    check_report(out, cells)
