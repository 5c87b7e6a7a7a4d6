"""What the test modules share (tests/conftest.py exposes it as fixtures; benchmarks import it too).

- `support.configs`: `composed(overrides, name)` (clears Hydra's global state itself), `METHODS` (every
  method shipped in conf/method/), `PAPER_METHODS`, `CONF_DIR`, `REPO_ROOT`.
- `support.scripted`: `ScriptedEngine`, the one scripted engine (as DSPy's ``DummyLM``), `scripted_lm`,
  `scripted_factory`, `refuse`, `loopback_answers`; `Oracle` (every step answered by the simulator),
  `oracle_for`, `oracle_factory`.
- `support.loopback`: the loopback endpoints `LoopbackLLM` and `FlakyLLM` (one request handler),
  `refused_api_base`, `LlamaCppServer` (a real llama.cpp server process), `answer_for`.
- `support.planning`: `up_env`, unified-planning's environment set up for the tests.

The modules import nothing heavy at package level: `support.loopback` needs only the standard library.
"""
