"""The helpers the test modules share, one module per concern, imported as ``support.<module>`` (tests/conftest.py hands
some out as fixtures; benchmarks import them too). Each module's docstring says what it holds and who uses it; the most
used:

- `support.configs`: `composed(overrides, name)` (clears Hydra's global state itself), `METHODS` (every method shipped
  in conf/method/), `PAPER_METHODS`, `SHIPPED`, `CONF_DIR`, `REPO_ROOT`, `TESTS_DIR`.
- `support.scripted`: `ScriptedEngine`, the one scripted engine (as DSPy's ``DummyLM``), `scripted_lm`,
  `scripted_factory`, `refuse`, `loopback_answers`; `Oracle` (every step answered by the simulator), `PlanOracle`,
  `oracle_for`, `oracle_factory`.
- `support.loopback`: the loopback endpoints `LoopbackLLM` and `FlakyLLM` (one request handler), `refused_api_base`,
  `free_port`, `LlamaCppServer` (a real llama.cpp server process), `answer_for`.
- `support.planning`: `up_env`, unified-planning's environment set up for the tests.

The package imports nothing itself, and `support.loopback` needs only the standard library.
"""
