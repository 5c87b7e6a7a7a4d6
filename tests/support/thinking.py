"""A scripted model that answers as a reasoning model does: `ThinkingEngine` puts its thinking (with a decoy answer) in
``<think>`` tags before the answer, or in a thinking part with its token count; `episode_with` plays one episode with
it. Used by the thinking tests and the browser test of the viewer's step cards."""

from __future__ import annotations

from pathlib import Path

from dspy.lm15 import Message, Response, ThinkingPart, Usage

from ip_runtime.lm import read_transcript
from support.reasoning_proxy import REASONING_TOKENS, thought_for
from support.scripted import ScriptedEngine


class ThinkingEngine(ScriptedEngine):
    """The scripted engine answering as a reasoning model: its thinking (with a decoy answer) in `<think>`
    tags before the answer, or as a thinking part with its token count (`reasoning_content` downstream)."""

    def __init__(self, answer, form: str) -> None:
        super().__init__(answer)
        self.form = form

    def complete(self, request):
        plain = super().complete(request)
        thought = thought_for(len(self.calls))
        if self.form == "think_tags":
            message = Message.assistant(f"<think>\n{thought}\n</think>\n\n{plain.message.parts[0].text}")
            usage = plain.usage
        else:
            message = Message(role="assistant", parts=(ThinkingPart(thought), plain.message.parts[0]))
            usage = Usage(input_tokens=plain.usage.input_tokens,
                          output_tokens=plain.usage.output_tokens + REASONING_TOKENS, reasoning_tokens=REASONING_TOKENS)
        return Response(id=None, model="scripted", message=message, finish_reason="stop", usage=usage)


def episode_with(form: str | None, run_dir: Path) -> tuple[dict, list[dict]]:
    from ip_runtime.domains import load_domain
    from ip_runtime.lm import TranscribedLM
    from ip_runtime.planning.generators import generate
    from ip_runtime.records.episode import read_jsonl
    from ip_runtime.run.job import run
    from support.configs import composed
    from support.scripted import Oracle

    dom = load_domain("blocksworld")
    oracle = Oracle(dom, {p.text: p.task(dom) for p in generate(dom, 3, 1, 0)})

    def factory(writer):
        eng = ThinkingEngine(oracle, form) if form else ScriptedEngine(oracle)
        return TranscribedLM("local/scripted", engine=eng, async_engine=eng.asynchronous(), transcript=writer,
                             lm_name="scripted", cache=False, num_retries=0)

    run(composed(["domain=blocksworld", "n=3", "count=1", "method=inverse_prompt", f"run_dir={run_dir}",
                  "progress=false"]), lm_factory=factory)
    (record,) = read_jsonl(run_dir / "episodes.jsonl")
    return record, read_transcript(run_dir / "transcripts.jsonl")
