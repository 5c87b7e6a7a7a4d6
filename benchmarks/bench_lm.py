"""Figures for the embedded model on this machine (a script, not a test).

    LITELLM_LOCAL_MODEL_COST_MAP=True .venv/bin/python benchmarks/bench_lm.py [--json]

Prints: model load time; prompt and generated tokens/s through `build_lm("embedded")` beside
llama.cpp's own rate for the same model and settings (raw `Llama.eval`/`sample`, the physical limit);
the speed-up of a call that shares a few-shot prefix with the previous one over a cold call (KV cache
reset); and the share of typed answers (40-value Literal inside a nested model) that parse.

    .venv/bin/python benchmarks/bench_lm.py --loop [--refinements 2] [--slots 16] [--threads 1] [--grammar full]
    .venv/bin/python benchmarks/bench_lm.py --run RUN_DIR

`--loop` runs one episode of the default job (InversePrompt, blocksworld N=3, through
`ip_runtime.run.job.run`, DSPy cache off) and prints the share of prompt tokens reused from the
per-step contexts and where each call's time went: prompt evaluation, generation (decoding), sampling
(the grammar-constrained sampler chain and the rest of llama-cpp-python's call), the per-step context
restore/save, and what lies outside the engine (DSPy's adapter, transcripts), with the tokens evaluated
and how often the grammar refused the model's own token (`--grammar full`: llama-cpp-python's order, the
grammar over the whole vocabulary at every token, for a before/after). `--run` prints the reuse
share, per step, of any finished run from its transcripts.jsonl.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import dspy  # noqa: E402

from ip_runtime.lm import LlamaCppEngine, UsageMeter, build_lm  # noqa: E402

from ip_runtime.lm.probe import ATOMS, Answer, Fact, PickFact  # noqa: E402


GEN_PROMPT = [{"role": "user", "content": "Count from 1 to 400, separated by commas, and nothing else."}]


def raw_llama_rates(llama, n_gen: int) -> dict[str, float]:
    """llama.cpp's own rate: the same chat prompt, decoded greedily by `Llama.generate`, no DSPy layers."""
    from llama_cpp.llama_chat_format import Jinja2ChatFormatter

    template = llama.metadata["tokenizer.chat_template"]
    fmt = Jinja2ChatFormatter(template=template, eos_token="<|im_end|>", bos_token="<|im_start|>")
    tokens = llama.tokenize(fmt(messages=GEN_PROMPT).prompt.encode(), add_bos=False, special=True)
    llama.reset()
    perf_reset(llama)
    generated, first = 0, None
    start = time.perf_counter()
    for token in llama.generate(tokens, temp=0.0, top_k=40, top_p=0.95, min_p=0.05, repeat_penalty=1.0):
        if first is None:
            first = time.perf_counter()  # prompt evaluated, first token sampled
        if llama.token_eos() == token or generated >= n_gen:
            break
        generated += 1
    end = time.perf_counter()
    p = perf(llama)
    return {"prompt_tokens": len(tokens), "prompt_tok_s": p["n_p_eval"] / (p["t_p_eval_ms"] / 1000),
            "gen_tokens": generated, "gen_tok_s": generated / (end - start - p["t_p_eval_ms"] / 1000),
            "llama_cpp_decode_tok_s": p["n_eval"] / (p["t_eval_ms"] / 1000)}


def perf(llama) -> dict[str, float]:
    import llama_cpp

    data = llama_cpp.llama_perf_context(llama._ctx.ctx)
    return {"t_p_eval_ms": data.t_p_eval_ms, "n_p_eval": data.n_p_eval, "t_eval_ms": data.t_eval_ms,
            "n_eval": data.n_eval}


def perf_reset(llama) -> None:
    import llama_cpp

    llama_cpp.llama_perf_context_reset(llama._ctx.ctx)


def our_rates(lm, llama, n_gen: int) -> dict[str, float]:
    """The same prompt through build_lm's dspy.LM (adapter-free call, cache off, KV cache reset)."""
    llama.reset()
    perf_reset(llama)
    start = time.perf_counter()
    lm(messages=GEN_PROMPT, max_tokens=n_gen, temperature=0.0)
    wall = time.perf_counter() - start
    p = perf(llama)
    usage = lm.history[-1]["usage"]
    prompt_s = p["t_p_eval_ms"] / 1000
    # Everything that is not llama.cpp's prompt evaluation (DSPy, the chat template, sampling,
    # detokenising, transcript) is charged to generation: a conservative figure.
    return {"prompt_tokens": usage["prompt_tokens"], "prompt_tok_s": p["n_p_eval"] / prompt_s,
            "gen_tokens": usage["completion_tokens"], "gen_tok_s": usage["completion_tokens"] / (wall - prompt_s),
            "wall_s": wall, "llama_cpp_decode_tok_s": p["n_eval"] / (p["t_eval_ms"] / 1000)}


def demos(k: int) -> list[dspy.Example]:
    out = []
    for i in range(k):
        a, b = ATOMS[(7 * i) % len(ATOMS)], ["pickup", "putdown", "stack", "unstack"][i % 4]
        state = f"demo {i}: " + ", ".join(f"block b{j} rests on block b{j + 1}" for j in range(1, 7))
        out.append(dspy.Example(state=state, answer=Answer(fact=Fact(atom=a, holds=True), action=b)))
    return out


def prefix_speedup(lm, llama, rounds: int) -> dict[str, float]:
    """Latency of a call whose few-shot prefix is already in the KV cache vs the same call cold."""
    predict = dspy.Predict(PickFact)
    predict.demos = demos(8)
    cold, warm, prompt_tokens, reused, long_prompt_rates = [], [], 0, 0, []
    with dspy.context(lm=lm, adapter=dspy.JSONAdapter()):
        for r in range(rounds):
            llama.reset()  # cold: nothing of the prefix is cached
            perf_reset(llama)
            start = time.perf_counter()
            predict(state=f"round {r}: b1 is on b2", config={"max_tokens": 48})
            cold.append(time.perf_counter() - start)
            p = perf(llama)
            long_prompt_rates.append(p["n_p_eval"] / (p["t_p_eval_ms"] / 1000))
            start = time.perf_counter()  # warm: same instructions and demos, a different question
            predict(state=f"round {r}: b3 is on b4, b5 is clear", config={"max_tokens": 48})
            warm.append(time.perf_counter() - start)
            usage = lm.history[-1]["usage"]
            prompt_tokens = usage["prompt_tokens"]
            reused = (usage.get("prompt_tokens_details") or {}).get("cached_tokens") or 0
    return {"cold_s": statistics.median(cold), "warm_s": statistics.median(warm),
            "speedup": statistics.median(cold) / statistics.median(warm),
            "prompt_tokens": prompt_tokens, "reused_tokens": reused, "cold_prompt_tok_s": max(long_prompt_rates)}


def typed_parse_share(lm, n: int) -> dict[str, float]:
    predict = dspy.Predict(PickFact)
    ok, times = 0, []
    with dspy.context(lm=lm, adapter=dspy.JSONAdapter()), UsageMeter() as usage:
        for i in range(n):
            state = f"b{i % 6 + 1} is on b{(i + 1) % 6 + 1}; b{(i + 2) % 6 + 1} is on the table; the hand is empty"
            start = time.perf_counter()
            try:
                answer = predict(state=state, config={"temperature": round(0.1 * i, 1)}).answer
                ok += isinstance(answer, Answer) and answer.fact.atom in ATOMS
            except dspy.utils.exceptions.AdapterParseError:
                pass
            times.append(time.perf_counter() - start)
    return {"parsed": ok, "calls": n, "share": ok / n, "median_call_s": statistics.median(times),
            "lm_calls": usage.lm_calls}


def reuse_share(transcript_lines: list[dict]) -> dict[str, object]:
    """Prompt tokens reused (`cached_prompt_tokens`) over prompt tokens, in all and per step."""
    per: dict[str, list[int]] = {}
    for line in transcript_lines:
        if line.get("cache_hit") or not line.get("prompt_tokens"):
            continue
        step = str((line.get("tags") or {}).get("step", "?"))
        acc = per.setdefault(step, [0, 0, 0])
        acc[0] += int(line.get("cached_prompt_tokens") or 0)
        acc[1] += int(line["prompt_tokens"])
        acc[2] += 1
    reused, total = sum(a[0] for a in per.values()), sum(a[1] for a in per.values())
    return {"share": reused / total if total else None, "reused": reused, "prompt_tokens": total,
            "calls": sum(a[2] for a in per.values()),
            "steps": {k: {"share": a[0] / a[1], "calls": a[2], "mean_prompt": a[1] / a[2]} for k, a in sorted(per.items())}}


def print_reuse(figures: dict) -> None:
    print(f"  prompt tokens reused         {figures['reused']:,}/{figures['prompt_tokens']:,} = {figures['share']:.1%}"
          f" over {figures['calls']} calls")
    for step, f in figures["steps"].items():
        print(f"    {step:<16} {f['share']:6.1%}  ({f['calls']} calls, mean prompt {f['mean_prompt']:.0f} tokens)")


def loop_figures(refinements: int, slots: int, threads: int | None, grammar: str = "check_first") -> dict:
    """One default-job episode through the runner; per-call engine timings and the reuse share."""
    import tempfile

    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from ip_runtime.lm import current_tags, read_transcript
    from ip_runtime.run.job import run

    repo = Path(__file__).resolve().parent.parent
    out = Path(tempfile.mkdtemp(prefix="bench-lm-loop-"))
    overrides = ["count=1", f"max_refinements={refinements}", "cache=false", f"run_dir={out}", "progress=false",
                 f"lm.prompt_cache_slots={slots}", f"lm.grammar_sampling={grammar}"] + ([f"lm.n_threads={threads}"] if threads else [])
    GlobalHydra.instance().clear()
    with initialize_config_dir(config_dir=str(repo / "conf"), version_base=None):
        cfg = compose("config", overrides=overrides)
    GlobalHydra.instance().clear()
    timings: list[dict] = []

    def factory(writer):
        lm = build_lm(cfg.lm, transcript=writer, cache=False)
        engine, plain = lm.engine, lm.engine.complete

        def complete(request):
            start = time.perf_counter()
            response = plain(request)
            timings.append({"step": current_tags().get("step"), "engine": time.perf_counter() - start,
                            **engine.last_timing})
            return response

        engine.complete = complete
        return lm

    start = time.perf_counter()
    summary = run(cfg, lm_factory=factory)
    wall = time.perf_counter() - start
    lines = read_transcript(out / "transcripts.jsonl")
    latency = sum(float(x.get("latency_s") or 0) for x in lines)
    keys = ("prompt_eval", "generation", "sampling", "restore", "save")
    totals = {k: sum(t.get(k, 0.0) for t in timings) for k in keys}
    totals["outside the engine"] = max(0.0, latency - sum(t["engine"] for t in timings))
    medians = {k: statistics.median(t.get(k, 0.0) for t in timings) for k in keys}
    grammar_tokens = sum(t.get("grammar_tokens", 0) for t in timings)
    refusals = sum(t.get("grammar_refusals", 0) for t in timings)
    return {"grammar_sampling": grammar, "grammar_tokens": grammar_tokens, "grammar_refusals": refusals,
            "new_prompt_tokens": sum(int(x.get("prompt_tokens") or 0) - int(x.get("cached_prompt_tokens") or 0)
                                     for x in lines),
            "completion_tokens": sum(int(x.get("completion_tokens") or 0) for x in lines),
            "wall_s": wall, "calls": len(timings), "episode_wall_s": summary.rows[0].wall_s if summary.rows else None,
            "totals_s": totals, "median_s": medians, "reuse": reuse_share(lines), "slots": slots,
            "threads": build_lm(cfg.lm, cache=False).engine.model().llama.n_threads, "run_dir": str(out),
            "load_average": os.getloadavg()[0]}


def print_loop(f: dict) -> None:
    print(f"one default-job episode (InversePrompt, blocksworld N=3): {f['calls']} calls in {f['wall_s']:.0f} s, "
          f"threads={f['threads']}, prompt_cache_slots={f['slots']}, grammar_sampling={f['grammar_sampling']}, "
          f"load average {f['load_average']:.1f}")
    print_reuse(f["reuse"])
    print(f"  tokens evaluated: {f['new_prompt_tokens']:,} prompt (not reused), {f['completion_tokens']:,} generated")
    if f["grammar_tokens"]:
        print(f"  grammar: refused the model's own token at {f['grammar_refusals']:,} of {f['grammar_tokens']:,} "
              f"generated tokens ({f['grammar_refusals'] / f['grammar_tokens']:.1%}); only those filtered the "
              "whole vocabulary")
    total = sum(f["totals_s"].values())
    print("  time per call (median) and in all:")
    for k, v in f["totals_s"].items():
        med = f["median_s"].get(k)
        print(f"    {k:<20} {'' if med is None else f'{med:6.2f} s':>8}   {v:7.1f} s  {v / total:6.1%}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--loop", action="store_true", help="one default-job episode: reuse share and time split")
    parser.add_argument("--refinements", type=int, default=2, help="--loop: max_refinements of the episode")
    parser.add_argument("--slots", type=int, default=16, help="--loop: lm.prompt_cache_slots (0: one live context)")
    parser.add_argument("--threads", type=int, default=None, help="--loop: lm.n_threads (default: the engine's)")
    parser.add_argument("--grammar", choices=("check_first", "full"), default="check_first",
                        help="--loop: lm.grammar_sampling (full: the whole vocabulary at every token)")
    parser.add_argument("--run", type=Path, help="print the reuse share of a finished run's transcripts")
    parser.add_argument("--gen-tokens", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3, help="alternating raw/ours rate measurements")
    parser.add_argument("--rounds", type=int, default=3, help="cold/warm pairs for the prefix speed-up")
    parser.add_argument("--typed", type=int, default=10)
    parser.add_argument("--json", action="store_true", help="print the figures as one JSON object")
    args = parser.parse_args()
    if args.run:
        from ip_runtime.lm import read_transcript

        path = args.run / "transcripts.jsonl" if args.run.is_dir() else args.run
        print(f"{path}:")
        print_reuse(reuse_share(read_transcript(path)))
        return
    if args.loop:
        figures = loop_figures(args.refinements, args.slots, args.threads, args.grammar)
        if args.json:
            print(json.dumps(figures, indent=2))
        else:
            print_loop(figures)
        return

    engine = LlamaCppEngine()
    start = time.perf_counter()
    load_s = engine.load()
    first_load = time.perf_counter() - start
    llama = engine.model().llama
    lm = build_lm("embedded", cache=False)
    lm.engine.load()  # same settings: the process-wide model, no second load

    raw_llama_rates(llama, 16)  # warm-up (page in the weights)
    # Alternate the two and keep the best of each: other processes share these 2 cores.
    runs = [(raw_llama_rates(llama, args.gen_tokens), our_rates(lm, llama, args.gen_tokens))
            for _ in range(args.repeats)]
    raw = max((r for r, _ in runs), key=lambda r: r["gen_tok_s"])
    ours = max((o for _, o in runs), key=lambda o: o["gen_tok_s"])
    prefix = prefix_speedup(lm, llama, args.rounds)
    typed = typed_parse_share(lm, args.typed)

    figures = {"load_s": load_s, "load_wall_s": first_load, "raw": raw, "ours": ours, "prefix": prefix,
               "typed": typed, "gen_ratio": ours["gen_tok_s"] / raw["gen_tok_s"],
               "prompt_ratio": ours["prompt_tok_s"] / raw["prompt_tok_s"]}
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(f"embedded model: SmolLM2-135M-Instruct Q4_1, n_ctx={llama.n_ctx()}, threads={llama.n_threads}")
    print(f"  load time                    {load_s:8.2f} s")
    print(f"  prompt tokens/s  ours        {ours['prompt_tok_s']:8.0f}   llama.cpp raw {raw['prompt_tok_s']:8.0f}"
          f"   ({figures['prompt_ratio']:.0%}; {ours['prompt_tokens']} prompt tokens)")
    print(f"  gen tokens/s     ours        {ours['gen_tok_s']:8.1f}   llama.cpp raw {raw['gen_tok_s']:8.1f}"
          f"   ({figures['gen_ratio']:.0%}; {ours['gen_tokens']} vs {raw['gen_tokens']} tokens;"
          f" llama.cpp's decode counter {raw['llama_cpp_decode_tok_s']:.1f} / {ours['llama_cpp_decode_tok_s']:.1f})")
    print(f"  shared-prefix call           {prefix['warm_s']:8.2f} s   cold {prefix['cold_s']:.2f} s"
          f"   speed-up {prefix['speedup']:.1f}x ({prefix['reused_tokens']}/{prefix['prompt_tokens']}"
          " prompt tokens reused)")
    print(f"  prompt tokens/s, cold few-shot prompt (ours)  {prefix['cold_prompt_tok_s']:.0f}")
    print(f"  typed answers that parse     {typed['parsed']:5d}/{typed['calls']}"
          f"   ({typed['share']:.0%}; median {typed['median_call_s']:.2f} s per call)")


if __name__ == "__main__":
    main()
