"""Old home of the scripted engine and the oracle: they live in `support.scripted` now.

Kept so that a branch written against ``from fakes import ...`` still imports after the merge; new code
imports `support.scripted`. Delete once nothing imports it.
"""

from support.scripted import Oracle, ScriptedEngine, parse_inputs, scripted_lm  # noqa: F401
