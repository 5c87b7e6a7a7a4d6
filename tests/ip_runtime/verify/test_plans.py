"""`ip_runtime.verify.plans`: plans read from an ip-run run directory with their recorded claims: every attempt judged
again gives the episode's own verdicts step by step, and the final plans judged by the external validator match the
episodes' success."""

from __future__ import annotations

import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from support.scripted import oracle_for
from support.verify import composed, factory, records

from ip_runtime.domains import load_domain
from ip_runtime.planning.generators import generate
from ip_runtime.verify import run


# ------------------------------------------------------------------------ run directories
def _bad_claims_planner(oracle):
    """A planner whose first attempt claims a wrong state at its second step (so the validator rejects it)."""
    def answer(step, x):
        out = oracle(step, x)
        if step == "plan_next" and len(x["previous_actions"]) == 1 and out["action"] != "(done)":
            out = {**out, "next_state": out["next_state"][:-1]}
        return out
    return answer

def test_a_run_directory_with_its_recorded_claims(tmp_path):
    from ip_runtime.records.episode import read_records
    from ip_runtime.run.job import run as run_episodes

    d = load_domain("blocksworld")
    problems = generate(d, 3, 2, seed=0)
    oracle = oracle_for(d, problems)
    ep_dir = tmp_path / "episodes"
    run_episodes(composed(["count=2", f"run_dir={ep_dir}", "method=inverse_prompt", "progress=false",
                           "max_refinements=2"], name="config"), lm_factory=factory(_bad_claims_planner(oracle)))
    episodes = list(read_records(ep_dir / "episodes.jsonl"))
    assert any(st.verdict is False for r in episodes for st in r.steps)
    v_dir = tmp_path / "v"
    run(composed([f"plans={ep_dir}", "method=inverse_prompt", f"run_dir={v_dir}", "progress=false",
                  "verify.claims=recorded", "verify.attempts=all", "verify.all_steps=true"]),
        lm_factory=factory(oracle))
    recs = records(v_dir)
    assert len(recs) == sum(r.attempts for r in episodes)
    for ep in episodes:
        for a in range(1, ep.attempts + 1):
            r = recs[f"{ep.key}#a{a}"]
            own = [st for st in ep.steps if st.attempt == a and st.action]
            assert [st.action for st in r.steps] == [st.action for st in own]
            # the same chain on the same inputs: the episode's verdicts, step by step
            assert [st.claimed_state for st in r.steps] == [st.claimed_state for st in own]
            assert [st.verdict for st in r.steps] == [st.verdict for st in own], (ep.key, a)
    final = tmp_path / "final"
    run(composed([f"plans={ep_dir}", "method=external_validator", f"run_dir={final}", "progress=false"]))
    fin = records(final)
    assert {r.id for r in fin.values()} == {ep.key for ep in episodes}
    for ep in episodes:
        assert fin[ep.key].plan == ep.plan and fin[ep.key].valid == ep.success
