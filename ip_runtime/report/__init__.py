"""Tables, plots and the verification report read from run directories (`ip-report`).

`ip_runtime.report` keeps the public names it had as a single module (they live in `report.tables`).
"""

from ip_runtime.report.tables import *  # noqa: F401,F403
from ip_runtime.report.tables import __all__  # noqa: F401
# public module-level names of the old module that its __all__ did not list
from ip_runtime.report.tables import EPISODES_FILE, Z95, Scenario  # noqa: F401,E402
