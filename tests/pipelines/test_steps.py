"""`pipelines.steps`: `sample_config` gives each sample of a typed step its rollout id and another seed where the LM or
its engine has one (none where no seed is configured)."""

from __future__ import annotations

import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import dspy
from support.scripted import scripted_lm


def test_a_sample_asks_for_another_seed_where_the_lm_or_its_engine_has_one():
    from pipelines.steps import sample_config

    lm, eng = scripted_lm(lambda step, x: {})
    with dspy.context(lm=lm):
        assert sample_config(2) == {"rollout_id": 2}  # no seed configured: none is added
        eng.seed = 5  # an engine seeding its calls itself, as the embedded model does
        assert sample_config(2) == {"rollout_id": 2, "seed": 7}
        lm.kwargs["seed"] = 1
        assert sample_config(2) == {"rollout_id": 2, "seed": 3}
