"""Everything that is not prompting: PDDL and the simulator, planning, validation, LMs, the robot runtime,
the job engine and the apps. The layers, bottom up (an import only ever points down; `lint-imports`
checks it): `core` → `sim` → `domains`, `records`, `lm`, `runtime`, `validation`, `scoring`, `planning`
→ `signatures/`, `pipelines/` → `report`, `view` → `jobs` → `run`, `verify`, `optimize` → `cli`.
"""

from ip_runtime.compat import install as _install_moved_paths

_install_moved_paths()
