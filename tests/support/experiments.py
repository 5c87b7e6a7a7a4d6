"""`exp(name)`: the override that selects conf/experiment/<name>.yaml, for the experiment-config and launcher tests."""

from __future__ import annotations


def exp(name: str) -> str:
    return f"experiment={name}"
