"""`pipelines.search`: the tree search over proposals (`run_search`), driven by hand-made `expand` and `end`.

What is checked: depth first search (the first proposed child first, backtracking from a dead end to the next untried
sibling, higher up when a whole subtree is cut); beam search (level by level, the ``width`` children proposed most often
kept, ties in proposal order, the others pruned); rejected, unreadable and already visited candidates cut and never
expanded; a branch that ends (the planner's done, or a claimed state meeting the goal) goal-checked by `end`, accepted
or cut; ``max_expansions`` bounding the work and ``max_depth`` the branches; the status of every node, the path and the
tree recorded (`SearchResult.tree`). Through whole scripted episodes with the validator as critic: DFS backtracks from a
dead end to the other branch, beam keeps ``width`` nodes and records the pruned ones, and a search is bounded in
expansions.

A toy tree (`Toy`) lists each node's children by the action that led to the node; a child's claimed state is the set of
its action unless given, so every node is new unless a test says otherwise.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import pytest

from pipelines.search import STATUSES, Node, SearchResult, run_search

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from support.branching_problem import DOMAIN, IP, PLAN, PROBLEM, TASK, play, wrong_state
from support.scripted import Oracle

from pipelines.config import MethodConfig


# ----------------------------------------------------------------------------------------------- search
def test_a_dead_end_makes_dfs_backtrack_and_find_the_other_branch():
    oracle = Oracle(DOMAIN, {PROBLEM.text: TASK})
    detour = next(a for a in TASK.ground_actions if a.applicable(TASK.init) and a != PLAN[0])
    asked: dict[int, int] = {}

    def answer(step, x):
        out = oracle(step, x)
        if step != "plan_next":
            return out
        prev = x["previous_actions"]
        if not prev:  # the root: the detour first, the oracle's step second
            asked[0] = asked.get(0, 0) + 1
            if asked[0] == 1:
                return {"action": str(detour), "next_state": sorted(detour.apply(TASK.init))}
            return out
        if prev == [str(detour)]:  # below the detour every proposal claims a wrong state: a dead end
            return {**out, "next_state": wrong_state(x)}
        return out

    method = MethodConfig(name="dfs", demos="none", steps=IP, search="dfs", proposals=2)
    res, eng, score, _ = play(method, answer)
    assert score.success and res.validator_accepted is True
    (tree,) = res.search
    nodes = {n["id"]: n for n in tree["nodes"]}
    first, second = [n for n in tree["nodes"] if n["parent"] == 0]
    assert first["action"] == str(detour) and first["status"] == "dead_end"
    below = [n for n in tree["nodes"] if n["parent"] == first["id"]]
    assert below and all(n["status"] == "rejected" and n["verdict"] is False for n in below)
    assert second["action"] == str(PLAN[0])
    path = []
    node = nodes[tree["solution"]]
    while node["parent"] is not None:
        path.append(node["action"])
        node = nodes[node["parent"]]
    assert path[::-1] == [str(a) for a in PLAN] == res.plan
    kept = [s for s in res.steps if s.candidate["chosen"]]
    assert [s.action for s in kept] == res.plan  # the solution's branch; every other judged node has its record too
    assert {s.candidate["node"] for s in res.steps} == {n["id"] for n in tree["nodes"] if n["parent"] is not None
                                                        and n["action"] != "(done)"}
    # the root: 2 samples, each judged; below the detour: 2 identical wrong samples, judged once; then one
    # unique proposal per node (2 samples, judged once); the goal check
    n = len(PLAN)
    assert len(eng.calls) == 1 + (2 + 8) + (2 + 4) + (n - 1) * (2 + 4) + 1

def test_beam_keeps_width_nodes_and_records_the_pruned():
    oracle = Oracle(DOMAIN, {PROBLEM.text: TASK})
    detour = next(a for a in TASK.ground_actions if a.applicable(TASK.init) and a != PLAN[0])
    calls = {"root": 0}

    def answer(step, x):
        out = oracle(step, x)
        if step == "plan_next" and not x["previous_actions"]:
            calls["root"] += 1
            if calls["root"] == 1:  # proposed once; the oracle's step twice: the beam keeps the latter
                return {"action": str(detour), "next_state": sorted(detour.apply(TASK.init))}
        return out

    method = MethodConfig(name="beam", demos="none", steps=IP, search="beam", proposals=3, width=1)
    res, _, score, _ = play(method, answer)
    assert score.success
    kids = [n for n in res.search[0]["nodes"] if n["parent"] == 0]
    # in the order of the vote: the step proposed twice first
    assert [(n["action"], n["count"], n["status"]) for n in kids] == [
        (str(PLAN[0]), 2, "accepted"), (str(detour), 1, "pruned")]

def test_search_is_bounded_in_expansions():
    def answer(step, x):  # every proposal is rejected: the search never ends by itself
        out = Oracle(DOMAIN, {PROBLEM.text: TASK})(step, x)
        return {**out, "next_state": wrong_state(x)} if step == "plan_next" else out

    method = MethodConfig(name="dfs", demos="none", steps=IP, search="dfs", proposals=2, max_expansions=1)
    res, eng, score, _ = play(method, answer)
    assert not score.success and res.search[0]["expansions"] == 1 and res.search[0]["exhausted"]
    assert len(eng.calls) == 1 + 2 + 4  # translate, two identical proposals judged once


ROOT_STATE = frozenset({"s0"})


@dataclass
class Kid:
    action: str
    status: str = "accepted"  # the validator's judgement: accepted | rejected | unreadable
    count: int = 1
    done: bool = False
    state: tuple[str, ...] | None = None  # None: the action itself, a state no other node claims


@dataclass
class Toy:
    """`expand` and `end` over a tree given as {action of a node (None: the root): its children}."""

    tree: dict[str | None, list[Kid]]
    goal: Callable[[Node], tuple[bool, str]] = lambda node: (True, "")
    expanded: list[str | None] = field(default_factory=list)
    ended: list[str | None] = field(default_factory=list)
    ids: Any = field(default_factory=lambda: itertools.count(1))

    def expand(self, node: Node) -> list[Node]:
        self.expanded.append(node.action)
        out = []
        for k in self.tree.get(node.action, []):
            accepted = k.status == "accepted"
            out.append(Node(next(self.ids), node.id, node.depth + 1, k.action,
                            frozenset(k.state if k.state is not None else {k.action}),
                            verdict=accepted if k.status != "unreadable" else None, status=k.status,
                            feedback="" if accepted else f"{k.action} is wrong", count=k.count, done=k.done))
        return out

    def end(self, node: Node) -> tuple[bool, str]:
        self.ended.append(node.action)
        return self.goal(node)


def root() -> Node:
    return Node(0, None, 0, None, ROOT_STATE, status="root")


def search(kind: str, toy: Toy, *, width: int = 2, max_expansions: int = 100, max_depth: int = 100,
           is_goal: Callable[[Node], bool] = lambda node: False) -> SearchResult:
    return run_search(kind, root(), toy.expand, toy.end, width=width, max_expansions=max_expansions,
                      max_depth=max_depth, is_goal=is_goal)


def status(result: SearchResult) -> dict[str | None, str]:
    return {n.action: n.status for n in result.nodes}


def actions(nodes: list[Node]) -> list[str | None]:
    return [n.action for n in nodes]


# --------------------------------------------------------------------------------------------------- dfs
def test_dfs_expands_the_first_proposed_child_first_and_stops_at_the_goal() -> None:
    toy = Toy({None: [Kid("a"), Kid("b")], "a": [Kid("a1", done=True)], "b": [Kid("b1", done=True)]})
    found = search("dfs", toy)
    assert toy.expanded == [None, "a"]
    assert toy.ended == ["a1"]
    assert found.solution is not None and found.solution.action == "a1"
    assert status(found) == {None: "root", "a": "accepted", "b": "accepted", "a1": "goal"}
    assert actions(found.path()) == ["a", "a1"]
    assert (found.expansions, found.exhausted) == (2, False)


def test_dfs_backtracks_from_a_dead_end_to_the_next_untried_sibling() -> None:
    toy = Toy({None: [Kid("a"), Kid("b")], "a": [Kid("a1", "rejected"), Kid("a2", "rejected")],
               "b": [Kid("b1", done=True)]})
    found = search("dfs", toy)
    assert toy.expanded == [None, "a", "b"]
    assert status(found) == {None: "root", "a": "dead_end", "b": "accepted", "a1": "rejected", "a2": "rejected",
                             "b1": "goal"}
    assert actions(found.path()) == ["b", "b1"]
    by_action = {n.action: n for n in found.nodes}
    assert (by_action["a1"].feedback, by_action["a1"].verdict) == ("a1 is wrong", False)  # the cut keeps its verdict


def test_dfs_backtracks_higher_up_when_a_whole_subtree_is_cut() -> None:
    toy = Toy({None: [Kid("a"), Kid("b")], "a": [Kid("c")], "c": [Kid("c1", "rejected")],
               "b": [Kid("b1", done=True)]})
    found = search("dfs", toy)
    assert toy.expanded == [None, "a", "c", "b"]
    assert status(found)["c"] == "dead_end"
    assert status(found)["a"] == "accepted"  # it had a child that went on: not a dead end itself
    assert found.solution is not None and found.solution.action == "b1"


def test_dfs_with_every_branch_cut_is_exhausted_and_fails() -> None:
    toy = Toy({None: [Kid("a", "rejected"), Kid("b", "unreadable")]})
    found = search("dfs", toy)
    assert found.solution is None
    assert (found.expansions, found.exhausted) == (1, True)
    assert status(found) == {None: "root", "a": "rejected", "b": "unreadable"}  # the root is never a dead end
    assert found.path() == []


# ------------------------------------------------------------------------------------------ both kinds
@pytest.mark.parametrize("kind", ["dfs", "beam"])
def test_rejected_and_unreadable_candidates_are_cut_and_never_expanded(kind: str) -> None:
    toy = Toy({None: [Kid("x", "rejected"), Kid("y", "unreadable"), Kid("z")], "z": [Kid("z1", done=True)],
               "x": [Kid("never", done=True)], "y": [Kid("never2", done=True)]})
    found = search(kind, toy, width=3)
    assert toy.expanded == [None, "z"]
    assert status(found) == {None: "root", "x": "rejected", "y": "unreadable", "z": "accepted", "z1": "goal"}
    assert toy.ended == ["z1"]


@pytest.mark.parametrize("kind", ["dfs", "beam"])
def test_a_candidate_claiming_an_already_reached_state_is_cut_as_visited(kind: str) -> None:
    toy = Toy({None: [Kid("a", state=("s1",)), Kid("b", state=("s1",)), Kid("c")],
               "a": [Kid("undo", state=("s0",))], "c": [Kid("c1", done=True)]})
    found = search(kind, toy, width=3)
    assert status(found) == {None: "root", "a": "dead_end", "b": "visited", "c": "accepted", "undo": "visited",
                             "c1": "goal"}
    assert "b" not in toy.expanded and "undo" not in toy.expanded


@pytest.mark.parametrize("kind", ["dfs", "beam"])
def test_a_branch_whose_goal_check_fails_is_cut_with_its_feedback_and_the_search_goes_on(kind: str) -> None:
    toy = Toy({None: [Kid("a", done=True), Kid("b")], "b": [Kid("b1", done=True)]},
              goal=lambda node: (node.action == "b1", "" if node.action == "b1" else "the tower is not built"))
    found = search(kind, toy)
    assert toy.ended == ["a", "b1"]
    by_action = {n.action: n for n in found.nodes}
    assert (by_action["a"].status, by_action["a"].feedback) == ("goal_rejected", "the tower is not built")
    assert found.solution is by_action["b1"]
    assert "a" not in toy.expanded  # an ended branch is never expanded


@pytest.mark.parametrize("kind", ["dfs", "beam"])
def test_a_claimed_state_meeting_the_goal_ends_the_branch_without_done(kind: str) -> None:
    toy = Toy({None: [Kid("a")], "a": [Kid("g")], "g": [Kid("beyond", done=True)]})
    found = search(kind, toy, is_goal=lambda node: "g" in node.state)
    assert toy.ended == ["g"]
    assert toy.expanded == [None, "a"]
    assert found.solution is not None and found.solution.action == "g"


@pytest.mark.parametrize("kind", ["dfs", "beam"])
def test_max_depth_stops_a_branch_without_expanding_it(kind: str) -> None:
    chain = {None: [Kid("d1")], "d1": [Kid("d2")], "d2": [Kid("d3")], "d3": [Kid("d4", done=True)]}
    toy = Toy(chain)
    found = search(kind, toy, max_depth=2)
    assert toy.expanded == [None, "d1"]
    assert status(found) == {None: "root", "d1": "accepted", "d2": "depth"}
    assert (found.solution, found.expansions, found.exhausted) == (None, 2, True)
    assert actions(found.path()) == ["d1", "d2"]  # a failed search shows its deepest branch


@pytest.mark.parametrize("kind", ["dfs", "beam"])
def test_max_expansions_bounds_the_work_and_marks_the_frontier_unexpanded(kind: str) -> None:
    endless: dict[str | None, list[Kid]] = {None: [Kid("n1")], **{f"n{i}": [Kid(f"n{i + 1}")] for i in range(1, 50)}}
    toy = Toy(endless)
    found = search(kind, toy, max_expansions=3)
    assert toy.expanded == [None, "n1", "n2"]
    assert (found.solution, found.expansions, found.exhausted) == (None, 3, False)
    assert status(found)["n3"] == "unexpanded"
    assert actions(found.path()) == ["n1", "n2", "n3"]


def test_dfs_out_of_expansions_marks_every_untried_sibling_unexpanded() -> None:
    toy = Toy({None: [Kid("a"), Kid("b"), Kid("c")], "a": [Kid("a1", done=True)]})
    found = search("dfs", toy, max_expansions=1)
    assert toy.expanded == [None]
    assert status(found) == {None: "root", "a": "unexpanded", "b": "unexpanded", "c": "unexpanded"}


def test_beam_out_of_expansions_marks_the_rest_of_the_level_and_the_next_one_unexpanded() -> None:
    toy = Toy({None: [Kid("a"), Kid("b"), Kid("c")], "a": [Kid("a1")], "b": [Kid("b1")]})
    found = search("beam", toy, width=3, max_expansions=2)
    assert toy.expanded == [None, "a"]
    assert status(found) == {None: "root", "a": "accepted", "b": "unexpanded", "c": "unexpanded",
                             "a1": "unexpanded"}
    assert found.expansions == 2


# -------------------------------------------------------------------------------------------------- beam
def test_beam_keeps_the_width_most_proposed_children_and_prunes_the_rest() -> None:
    toy = Toy({None: [Kid("a", count=1), Kid("b", count=3), Kid("c", count=2), Kid("d", count=2)],
               "b": [Kid("b1", "rejected")], "c": [Kid("c1", "rejected")]})
    found = search("beam", toy, width=2)
    assert status(found) == {None: "root", "a": "pruned", "b": "dead_end", "c": "dead_end", "d": "pruned",
                             "b1": "rejected", "c1": "rejected"}  # c before d: a tie goes by proposal order
    assert toy.expanded == [None, "b", "c"]
    assert (found.solution, found.exhausted) == (None, True)


def test_beam_goes_level_by_level_where_dfs_goes_deep_first() -> None:
    tree = {None: [Kid("a"), Kid("b")], "a": [Kid("a1")], "a1": [Kid("a2", done=True)], "b": [Kid("b1", done=True)]}
    beam, dfs = Toy(tree), Toy(tree)
    by_beam = search("beam", beam, width=2)
    by_dfs = search("dfs", dfs)
    assert beam.expanded == [None, "a", "b"]
    assert by_beam.solution is not None and by_beam.solution.action == "b1"
    assert dfs.expanded == [None, "a", "a1"]
    assert by_dfs.solution is not None and by_dfs.solution.action == "a2"


def test_beam_expands_the_kept_children_in_proposal_order() -> None:
    toy = Toy({None: [Kid("a", count=1), Kid("b", count=2)], "a": [Kid("a1", "rejected")],
               "b": [Kid("b1", "rejected")]})
    search("beam", toy, width=2)
    assert toy.expanded == [None, "a", "b"]  # b was proposed more often, a first


def test_beam_of_width_one_follows_the_most_proposed_child_only() -> None:
    toy = Toy({None: [Kid("a", count=1), Kid("b", count=2)], "a": [Kid("a1", done=True)], "b": [Kid("b1")],
               "b1": [Kid("b2", "rejected")]})
    found = search("beam", toy, width=1)
    assert toy.expanded == [None, "b", "b1"]
    assert status(found)["a"] == "pruned"
    assert (found.solution, found.exhausted) == (None, True)  # the pruned branch held the only goal


def test_an_unknown_search_raises_value_error_before_expanding() -> None:
    toy = Toy({None: [Kid("a")]})
    with pytest.raises(ValueError, match=r"unknown search 'bfs' \(beam \| dfs\)"):
        search("bfs", toy)
    assert toy.expanded == []


# ---------------------------------------------------------------------------------------- what is recorded
def test_the_tree_records_every_node_its_status_and_the_solution() -> None:
    toy = Toy({None: [Kid("a", "rejected"), Kid("b", count=2, state=("(q)", "(c)", "(x)", "(a)", "(m)", "(f)"))],
               "b": [Kid("b1", done=True)]})
    found = search("dfs", toy, width=1, max_expansions=5)
    found.nodes[-1].info["critics"] = {"combine": "any_reject"}  # recorded as is
    assert found.tree("dfs", 1, 5) == {
        "search": "dfs", "width": 1, "max_expansions": 5, "expansions": 2, "solved": True, "exhausted": False,
        "solution": 3,
        "nodes": [
            {"id": 0, "parent": None, "depth": 0, "action": None, "claimed_state": ["s0"], "verdict": None,
             "status": "root", "feedback": "", "count": 1},
            {"id": 1, "parent": 0, "depth": 1, "action": "a", "claimed_state": ["a"], "verdict": False,
             "status": "rejected", "feedback": "a is wrong", "count": 1},
            {"id": 2, "parent": 0, "depth": 1, "action": "b",
             "claimed_state": ["(a)", "(c)", "(f)", "(m)", "(q)", "(x)"], "verdict": True,
             "status": "accepted", "feedback": "", "count": 2},
            {"id": 3, "parent": 2, "depth": 2, "action": "b1", "claimed_state": ["b1"], "verdict": True,
             "status": "goal", "feedback": "", "count": 1, "critics": {"combine": "any_reject"}},
        ]}


def test_the_tree_of_a_failed_search_has_no_solution() -> None:
    toy = Toy({None: [Kid("a", "rejected")]})
    tree = search("beam", toy).tree("beam", 2, 100)
    assert (tree["solved"], tree["solution"], tree["exhausted"], tree["expansions"]) == (False, None, True, 1)
    assert [n["status"] for n in tree["nodes"]] == ["root", "rejected"]


def test_every_status_a_search_gives_is_a_listed_status() -> None:
    toy = Toy({None: [Kid("a", "rejected"), Kid("b", "unreadable"), Kid("c", state=("s0",)), Kid("d", done=True),
                      Kid("e", count=5), Kid("f"), Kid("g")], "e": [Kid("e1", "rejected")],
               "f": [Kid("f1")], "f1": [Kid("f2")]},
              goal=lambda node: (False, "no"))
    found = search("beam", toy, width=2, max_depth=2)
    seen = {n.status for n in found.nodes}
    assert seen == {"root", "accepted", "rejected", "unreadable", "visited", "goal_rejected", "dead_end", "pruned",
                    "depth"}
    assert seen <= set(STATUSES)
