"""``ip-verify``: judge given plans step by step with a method's validator chain, exactly as an episode
would, beside the simulator's truth (docs/verify.md).

    from ip_runtime.verify import run
    summary = run(cfg)            # a composed conf/verify.yaml; records in <run dir>/verifications.jsonl
"""

from ip_runtime.verify.config import VerifyConfig, VerifyOptions, settings_from
from ip_runtime.verify.job import VerifySummary, check_settings, format_summary, run
from ip_runtime.records.verification import VERIFICATIONS, VerificationRecord, read_verifications

__all__ = ["run", "settings_from", "check_settings", "format_summary", "VerifyConfig", "VerifyOptions",
           "VerifySummary", "VerificationRecord", "read_verifications", "VERIFICATIONS"]
