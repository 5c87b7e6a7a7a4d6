"""Helpers shared by several test modules."""

from __future__ import annotations



def exp(name: str) -> str:
    return f"experiment={name}"
