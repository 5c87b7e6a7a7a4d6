"""`ip_runtime.report.verify`: the verification report counts the same plans judged under two claims protocols apart,
one row per protocol."""

from __future__ import annotations

import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from support.verify import blocksworld_corpus, composed

from ip_runtime.verify import run


def test_a_sweep_over_the_claims_protocol_is_reported_per_protocol(tmp_path):
    d, problems, manifest, known = blocksworld_corpus(tmp_path, count=1)
    for claims in ("effects", "true"):
        run(composed([f"plans={manifest}", "method=external_validator", f"run_dir={tmp_path / 'sweep' / claims}",
                      "progress=false", f"verify.claims={claims}"]))
    from ip_runtime.report.verify import build_verify_report, load_verifications

    recs = load_verifications([tmp_path / "sweep"])
    assert len(recs) == 2 * len(known)  # the same plans under two configs: both counted, apart
    rep = build_verify_report(recs)
    assert [(c.protocol, c.judged, c.accuracy.k) for c in rep.plans] == [("effects", len(known), len(known)),
                                                                           ("true", len(known), len(known))]
