"""The one job engine every task type runs through (episodes, verifications, optimisation episodes)."""

from ip_runtime.jobs.engine import (ERROR_CHARS, Breaker, Engine, ItemType, JobCounts, JobStopped, Outcome, Pending, error_text,
                                    pending, refuse_other_config, superseded, write_view)

__all__ = ["Breaker", "Engine", "ItemType", "JobCounts", "Outcome", "Pending", "JobStopped", "error_text", "pending",
           "refuse_other_config", "superseded", "write_view", "ERROR_CHARS"]
