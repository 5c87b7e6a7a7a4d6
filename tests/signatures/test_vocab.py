"""`signatures.vocab`: in a domain's vocabulary (cooking) the inverse actions include the virtual ones and the plan
actions do not."""

from __future__ import annotations

import signatures as S
from ip_runtime.domains import load_domain


def test_cooking_inverse_vocabulary_has_the_virtual_actions():
    v = S.vocabulary(load_domain("cooking"), 3)
    assert "(remove ingredient1 pot1)" in v.inverse_actions
    assert "(remove ingredient1 pot1)" not in v.actions
