"""The records a job writes: episodes (`records.episode`) and verifications (`records.verification`).

`ip_runtime.records` keeps the public names it had as a single module (they live in `records.episode`).
"""

from ip_runtime.records.episode import *  # noqa: F401,F403
from ip_runtime.records.episode import __all__  # noqa: F401
