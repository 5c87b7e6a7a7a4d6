"""Plan validation by the simulator: `validate_plan`, the rule-based external validator, batch manifests.

`ip_runtime.validation` keeps the public names it had as a single module (they live in
`validation.validator`).
"""

from ip_runtime.validation.validator import *  # noqa: F401,F403
from ip_runtime.validation.validator import __all__  # noqa: F401
# a public function of the old module that its __all__ did not list
from ip_runtime.validation.validator import resolve_path  # noqa: F401,E402
