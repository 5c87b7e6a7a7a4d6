"""Grammar-constrained sampling that checks the chosen token instead of the whole vocabulary.

llama-cpp-python puts the grammar into its sampler chain ahead of the token choice, so for every generated
token the grammar is matched against all 49,152 tokens of SmolLM2's vocabulary: 28-51 ms per token, more
than the model's own forward pass (measured in `benchmarks/bench_lm.py`). llama.cpp's own programs
(`common_sampler_sample` in common/sampling.cpp, used by llama-cli and llama-server) do it the other way
round, and this module does the same:

1. run the sampler chain without the grammar and take its token;
2. ask the grammar about that one token;
3. only when the grammar refuses it, reset the candidates, apply the grammar to the whole vocabulary, run
   the chain again and take that token.

Greedy decoding (temperature 0) chooses the same token either way: the most likely token, when the grammar
allows it, is also the most likely allowed token. So answers at temperature 0 are identical token for token
(`tests/test_sampling.py` checks this on the real model). With temperature > 0 the answer is still drawn
from the allowed tokens only, with the random stream consumed differently, exactly as llama.cpp's own
server does it; `lm.grammar_sampling=full` restores llama-cpp-python's order.
"""

from __future__ import annotations

import ctypes
import math
from typing import Any

GRAMMAR_SAMPLING = ("check_first", "full")


class GrammarCheckedSampler:
    """Stands in for llama-cpp-python's `LlamaSampler` (`sample(ctx, idx)`, `close()`) when a grammar is set.

    `chain` is the `LlamaSampler` llama-cpp-python built without the grammar (penalties, then greedy or
    top-k/top-p/min-p/temperature/dist); the grammar is a sampler of its own that is applied to one token,
    or to all of them after a refusal, and told of every accepted token.
    """

    def __init__(self, chain: Any, model: Any, grammar: Any, n_vocab: int) -> None:
        import llama_cpp
        import numpy as np

        self._llama_cpp = llama_cpp
        self._np = np  # the per-token path below looks nothing up by import
        self.chain = chain
        self.grammar = llama_cpp.llama_sampler_init_grammar(
            model.vocab, grammar._grammar.encode("utf-8"), grammar._root.encode("utf-8"))
        if not self.grammar:
            chain.close()
            raise ValueError("llama.cpp could not build a sampler from this grammar")
        self.n_vocab = n_vocab
        self._data = (llama_cpp.llama_token_data * n_vocab)()
        self._view = np.ctypeslib.as_array(self._data)  # a structured view: id, logit, p
        self._ids = np.arange(n_vocab, dtype=self._view.dtype["id"])
        self._single = llama_cpp.llama_token_data(0, 0.0, 0.0)
        self.tokens = 0  # tokens sampled
        self.refusals = 0  # tokens the grammar refused, resampled over the whole vocabulary

    def _candidates(self, ctx: Any, idx: int) -> Any:
        llama_cpp = self._llama_cpp
        logits = llama_cpp.llama_get_logits_ith(ctx, idx)
        self._view["id"] = self._ids
        self._view["logit"] = self._np.ctypeslib.as_array(logits, shape=(self.n_vocab,))
        self._view["p"] = 0.0
        return llama_cpp.llama_token_data_array(
            ctypes.cast(self._data, llama_cpp.llama_token_data_p), self.n_vocab, -1, False)

    def _chosen(self, candidates: Any) -> int:
        if candidates.selected < 0:
            raise RuntimeError("the sampler chain selected no token")
        return int(candidates.data[candidates.selected].id)

    def sample(self, ctx: Any, idx: int = -1) -> int:
        llama_cpp = self._llama_cpp
        raw = ctx.ctx
        candidates = self._candidates(raw, idx)
        llama_cpp.llama_sampler_apply(self.chain.sampler, ctypes.byref(candidates))
        token = self._chosen(candidates)
        single = self._single
        single.id, single.logit, single.p = token, 1.0, 0.0
        one = llama_cpp.llama_token_data_array(ctypes.pointer(single), 1, -1, False)
        llama_cpp.llama_sampler_apply(self.grammar, ctypes.byref(one))
        if single.logit == -math.inf:
            self.refusals += 1
            candidates = self._candidates(raw, idx)
            llama_cpp.llama_sampler_apply(self.grammar, ctypes.byref(candidates))
            llama_cpp.llama_sampler_apply(self.chain.sampler, ctypes.byref(candidates))
            token = self._chosen(candidates)
        llama_cpp.llama_sampler_accept(self.grammar, token)
        llama_cpp.llama_sampler_accept(self.chain.sampler, token)
        self.tokens += 1
        return token

    def accept(self, token: int) -> None:
        self._llama_cpp.llama_sampler_accept(self.grammar, token)
        self.chain.accept(token)

    def reset(self) -> None:
        self._llama_cpp.llama_sampler_reset(self.grammar)
        self.chain.reset()

    def close(self) -> None:
        if self.grammar:
            self._llama_cpp.llama_sampler_free(self.grammar)
            self.grammar = None
        self.chain.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown: llama_cpp may be gone already
            pass


def checked_llama_class() -> type:
    """`llama_cpp.Llama` whose grammar-constrained sampling checks the chosen token first (see the module).

    The order is chosen per call by the instance's `grammar_sampling` attribute ("check_first" or "full"),
    which the engine sets under the model's lock before each call; the last call's sampler counts are
    kept in `last_grammar`.
    """
    global _CHECKED
    if _CHECKED is None:
        import llama_cpp

        class CheckedGrammarLlama(llama_cpp.Llama):
            grammar_sampling = "check_first"
            last_grammar: GrammarCheckedSampler | None = None

            def _init_sampler(self, *args: Any, grammar: Any = None, **kwargs: Any) -> Any:
                if grammar is None or self.grammar_sampling == "full":
                    self.last_grammar = None
                    return super()._init_sampler(*args, grammar=grammar, **kwargs)
                chain = super()._init_sampler(*args, grammar=None, **kwargs)
                self.last_grammar = GrammarCheckedSampler(chain, self._model, grammar, self._n_vocab)
                return self.last_grammar

        _CHECKED = CheckedGrammarLlama
    return _CHECKED


_CHECKED: type | None = None
