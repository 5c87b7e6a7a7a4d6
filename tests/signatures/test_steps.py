"""`signatures.steps`: every step signature has instructions and a description for each of its fields."""

from __future__ import annotations

import signatures as S


def test_every_signature_has_instructions_and_described_fields():
    for name, sig in S.SIGNATURES.items():
        assert len(sig.instructions) > 40, name
        for field_name, f in sig.fields.items():
            desc = (f.json_schema_extra or {}).get("desc", "")
            assert desc and not desc.startswith("${"), (name, field_name)
