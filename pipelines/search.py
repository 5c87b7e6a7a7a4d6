"""Search over the planner's proposals, with the method's validator as the critic.

The split follows llm-reasoners (`reasoners/base.py`): the world model is the planner's own belief (a node's
state is the state the planner claimed, never the simulator's), the search config is `expand` (sample a
node's candidates and judge each with the validator chain) and `end` (the goal check on a node), and the
algorithm is one of two plain functions over them, chosen by the method's ``search:``:

- ``dfs``: depth first, in the order the candidates were proposed; a node whose candidates are all rejected
  is a dead end and the search backtracks to the next untried sibling higher up;
- ``beam``: level by level, the ``width`` accepted nodes proposed most often kept (ties in proposal order),
  the others pruned.

A rejected candidate is cut (its verdict and feedback stay on the node); a candidate whose claimed state was
already reached elsewhere in the tree is cut as ``visited`` (a planner that picks a block up and puts it down
would loop); a branch ends when the planner says it is done or its claimed state meets the goal, and the
goal check then accepts it (the search's answer) or cuts it. At most ``max_expansions`` nodes are expanded,
so an attempt makes at most ``max_expansions x proposals`` planner calls and as many validator chains.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

__all__ = ["Node", "SearchResult", "run_search", "STATUSES"]

STATUSES = ("root", "accepted", "rejected", "unreadable", "visited", "pruned", "dead_end", "goal", "goal_rejected",
            "depth", "unexpanded")


@dataclass
class Node:
    """One node of the tree: the step that led to it (None at the root) and the belief state it claims."""

    id: int
    parent: int | None
    depth: int  # actions from the root
    action: str | None
    state: frozenset[str]
    verdict: bool | None = None  # the validator's verdict on the step into this node
    status: str = "accepted"
    feedback: str = ""
    count: int = 1  # how many of the parent's samples proposed this step
    done: bool = False  # the planner said (done): the node ends its branch
    payload: Any = None  # what the program needs to rebuild the step (its parsed action, record, ...)
    info: dict[str, Any] = field(default_factory=dict)  # recorded as is (votes, critics, cost)

    def as_dict(self) -> dict[str, Any]:
        return {"id": self.id, "parent": self.parent, "depth": self.depth, "action": self.action,
                "claimed_state": sorted(self.state), "verdict": self.verdict, "status": self.status,
                "feedback": self.feedback, "count": self.count, **self.info}


@dataclass
class SearchResult:
    solution: Node | None
    nodes: list[Node]
    expansions: int
    exhausted: bool  # the frontier ran empty (else the budget ran out, or a solution was found)

    def path(self, node: Node | None = None) -> list[Node]:
        """The nodes from the root's first child to `node` (default: the solution, else the deepest accepted
        node, so a failed search still shows its furthest branch)."""
        node = node or self.solution or max((n for n in self.nodes if n.status in ("accepted", "dead_end",
                                                                                   "unexpanded", "depth", "goal_rejected")),
                                            key=lambda n: (n.depth, -n.id), default=None)
        out: list[Node] = []
        by_id = {n.id: n for n in self.nodes}
        while node is not None and node.parent is not None:
            out.append(node)
            node = by_id[node.parent]
        return out[::-1]

    def tree(self, kind: str, width: int, max_expansions: int) -> dict[str, Any]:
        return {"search": kind, "width": width, "max_expansions": max_expansions, "expansions": self.expansions,
                "solved": self.solution is not None, "exhausted": self.exhausted,
                "solution": self.solution.id if self.solution else None, "nodes": [n.as_dict() for n in self.nodes]}


Expand = Callable[[Node], list[Node]]
End = Callable[[Node], tuple[bool, str]]


def run_search(kind: str, root: Node, expand: Expand, end: End, *, width: int, max_expansions: int,
               max_depth: int, is_goal: Callable[[Node], bool]) -> SearchResult:
    """Search from `root`. `expand(node)` returns its children, each already judged (verdict, status,
    done); `end(node)` is the goal check of a branch that ends at `node`; `is_goal(node)` says whether the
    planner's claimed state meets the goal (the branch then ends there, as a planner saying done does)."""
    nodes = [root]
    seen = {root.state}
    expansions = 0

    def children_of(node: Node) -> list[Node]:
        """Expand `node`; the accepted children that go on (ends are goal-checked here)."""
        nonlocal expansions
        expansions += 1
        kids = expand(node)
        nodes.extend(kids)
        going: list[Node] = []
        for kid in kids:
            if kid.status != "accepted":
                continue
            if kid.done or is_goal(kid):
                ok, fb = end(kid)
                kid.status, kid.feedback = ("goal", "") if ok else ("goal_rejected", fb)
                if ok:
                    return [kid]
                continue
            if kid.state in seen:
                kid.status = "visited"
                continue
            seen.add(kid.state)
            going.append(kid)
        if not going and all(k.status != "goal" for k in kids):
            node.status = "dead_end" if node.parent is not None else node.status
        return going

    if kind == "dfs":
        stack = [root]
        while stack:
            node = stack.pop()
            if expansions >= max_expansions:
                node.status = "unexpanded"
                for rest in stack:
                    rest.status = "unexpanded"
                return SearchResult(None, nodes, expansions, False)
            if node.depth >= max_depth:
                node.status = "depth"
                continue
            going = children_of(node)
            if going and going[0].status == "goal":
                return SearchResult(going[0], nodes, expansions, False)
            stack.extend(reversed(going))  # the first proposed child is explored first
        return SearchResult(None, nodes, expansions, True)
    if kind != "beam":
        raise ValueError(f"unknown search {kind!r} (beam | dfs)")
    level = [root]
    while level:
        following: list[Node] = []
        for i, node in enumerate(level):
            if expansions >= max_expansions:
                for rest in (*level[i:], *following):
                    rest.status = "unexpanded"
                return SearchResult(None, nodes, expansions, False)
            if node.depth >= max_depth:
                node.status = "depth"
                continue
            going = children_of(node)
            if going and going[0].status == "goal":
                return SearchResult(going[0], nodes, expansions, False)
            following.extend(going)
        ranked = sorted(following, key=lambda n: (-n.count, n.id))
        for cut in ranked[width:]:
            cut.status = "pruned"
        level = sorted(ranked[:width], key=lambda n: n.id)
    return SearchResult(None, nodes, expansions, True)
