"""`ip_runtime.sim.logic`: ground formulas evaluated (`holds`), explained (`failures`, one `Failure` kind per false
construct), rendered and simplified; lifted formulas grounded with and without static atoms (quantifiers expanded
over the typed objects, labelled by their instance bindings), walked (`map_lifted`: bound variables, negative
occurrences) and rendered with a binding; top-level conjunctions of literals split off; a node of no known
operator refused naming it."""

from __future__ import annotations

import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import dataclasses

import pytest

from ip_runtime.sim.logic import (
    TRUE,
    Failure,
    atoms_of,
    conjunction_of_literals,
    failures,
    ground,
    holds,
    lifted_leaves,
    lifted_literals,
    lifted_predicates,
    lifted_terms,
    map_lifted,
    render,
    render_lifted,
    simplify,
)

OBJECTS = {"block": ("a", "b"), "room": ("r1",)}


def objects_of(t: str) -> tuple[str, ...]:
    return OBJECTS[t]


ON_XY = ("atom", "on", ("?x", "?y"))
CLEAR_X = ("atom", "clear", ("?x",))
# (forall (?z - block) (clear ?z)), lifted, and ground over a, b
FORALL_CLEAR = ("forall", (("?z", "block"),), ("atom", "clear", ("?z",)))
G_FORALL_CLEAR = ("forall", "(forall (?z - block) (clear ?z))", (("?z = a", "(clear a)"), ("?z = b", "(clear b)")))
G_EXISTS_CLEAR = ("exists", "(exists (?z - block) (clear ?z))", (("?z = a", "(clear a)"), ("?z = b", "(clear b)")))


# ------------------------------------------------------------------------------------------ holds
def test_an_atom_holds_iff_it_is_in_the_state_closed_world():
    assert holds("(on a b)", {"(on a b)"}) is True
    assert holds("(on b a)", {"(on a b)"}) is False


def test_holds_for_the_connectives():
    s = {"(p)"}
    assert holds(("and", ()), s) is True and holds(TRUE, set()) is True
    assert holds(("or", ()), s) is False
    assert holds(("and", ("(p)", "(q)")), s) is False
    assert holds(("or", ("(q)", "(p)")), s) is True
    assert holds(("not", "(q)"), s) is True and holds(("not", "(p)"), s) is False
    assert [holds(("imply", a, b), s) for a, b in [("(p)", "(p)"), ("(p)", "(q)"), ("(q)", "(p)"), ("(q)", "(q)")]] \
        == [True, False, True, True]


def test_equality_is_object_identity():
    assert holds(("=", "a", "a"), set()) is True
    assert holds(("=", "a", "b"), set()) is False
    assert holds(("not", ("=", "a", "b")), set()) is True


def test_quantifiers_hold_over_their_expanded_instances():
    assert holds(G_FORALL_CLEAR, {"(clear a)", "(clear b)"}) is True
    assert holds(G_FORALL_CLEAR, {"(clear a)"}) is False
    assert holds(G_EXISTS_CLEAR, {"(clear b)"}) is True
    assert holds(G_EXISTS_CLEAR, set()) is False
    assert holds(("forall", "(forall (?z - room) (p ?z))", ()), set()) is True  # no instance: vacuously true
    assert holds(("exists", "(exists (?z - room) (p ?z))", ()), set()) is False


def test_atoms_of_collects_every_atom_but_not_equalities():
    g = ("and", ("(p)", ("not", "(q)"), ("or", ("(r)", ("=", "a", "b"))), ("imply", "(s)", "(t)"), G_EXISTS_CLEAR))
    assert atoms_of(g) == {"(p)", "(q)", "(r)", "(s)", "(t)", "(clear a)", "(clear b)"}
    out = {"(x)"}
    assert atoms_of("(p)", out) is out and out == {"(x)", "(p)"}


# ------------------------------------------------------------------------------------------ render
def test_render_writes_pddl_text_quantifiers_by_their_label():
    g = ("and", ("(p a)", ("not", "(q)"), ("or", ("(r)", ("=", "a", "b"))), ("imply", "(s)", "(t)"), G_FORALL_CLEAR))
    assert render(g) == "(and (p a) (not (q)) (or (r) (= a b)) (imply (s) (t)) (forall (?z - block) (clear ?z)))"
    assert render(("and", ())) == "(and)" and render(("or", ())) == "(or)"


def test_render_lifted_replaces_bound_terms_except_those_a_quantifier_rebinds():
    f = ("and", (ON_XY, ("not", ("=", "?x", "?y")),
                 ("forall", (("?x", "block"), ("?r", "room")), ("imply", ("atom", "at", ("?x", "?r")), CLEAR_X))))
    assert render_lifted(f, {"?x": "a", "?y": "b"}) == \
        "(and (on a b) (not (= a b)) (forall (?x - block ?r - room) (imply (at ?x ?r) (clear ?x))))"
    assert render_lifted(ON_XY) == "(on ?x ?y)"
    assert render_lifted(("or", ())) == "(or)" and render_lifted(("exists", (("?v", "room"),), ("and", ()))) == \
        "(exists (?v - room) (and))"


# ------------------------------------------------------------------------------------------ ground
def test_ground_without_static_atoms_keeps_every_construct():
    f = ("and", (ON_XY, ("=", "?x", "?y"), ("not", CLEAR_X), ("imply", CLEAR_X, ("or", (ON_XY,))), FORALL_CLEAR))
    assert ground(f, {"?x": "a", "?y": "b"}, objects_of) == (
        "and", ("(on a b)", ("=", "a", "b"), ("not", "(clear a)"), ("imply", "(clear a)", ("or", ("(on a b)",))),
                G_FORALL_CLEAR))


def test_ground_expands_several_variables_over_the_product_of_their_types():
    f = ("exists", (("?x", "block"), ("?r", "room")), ("atom", "at", ("?x", "?r", "?y")))
    assert ground(f, {"?y": "c"}, objects_of) == (
        "exists", "(exists (?x - block ?r - room) (at ?x ?r c))",
        (("?x = a, ?r = r1", "(at a r1 c)"), ("?x = b, ?r = r1", "(at b r1 c)")))


def test_ground_with_static_atoms_decides_them_and_simplifies():
    static = {"(road a b)": True, "(road b a)": False}
    fixed = static.get
    road = ("atom", "road", ("?x", "?y"))
    b = {"?x": "a", "?y": "b"}
    assert ground(road, b, objects_of, fixed) is True
    assert ground(road, {"?x": "b", "?y": "a"}, objects_of, fixed) is False
    assert ground(ON_XY, b, objects_of, fixed) == "(on a b)"  # not static: undecided
    assert ground(("=", "?x", "?y"), b, objects_of, fixed) is False
    assert ground(("not", ("=", "?x", "?y")), b, objects_of, fixed) is True
    assert ground(("not", ON_XY), b, objects_of, fixed) == ("not", "(on a b)")
    assert ground(("and", (road, ON_XY)), b, objects_of, fixed) == "(on a b)"  # one conjunct left: itself
    assert ground(("and", (road, ON_XY, CLEAR_X)), b, objects_of, fixed) == ("and", ("(on a b)", "(clear a)"))
    assert ground(("and", (ON_XY, ("=", "?x", "?y"))), b, objects_of, fixed) is False
    assert ground(("or", (ON_XY, road)), b, objects_of, fixed) is True
    assert ground(("or", (("=", "?x", "?y"),)), b, objects_of, fixed) is False
    assert ground(("and", ()), b, objects_of, fixed) is True and ground(("or", ()), b, objects_of, fixed) is False


def test_ground_with_static_atoms_simplifies_an_implication():
    fixed = {"(s)": True, "(f)": False}.get
    s, f, u, v = (("atom", n, ()) for n in ("s", "f", "u", "v"))
    assert ground(("imply", f, u), {}, objects_of, fixed) is True  # false antecedent
    assert ground(("imply", s, u), {}, objects_of, fixed) == "(u)"  # true antecedent: the consequent
    assert ground(("imply", s, f), {}, objects_of, fixed) is False
    assert ground(("imply", u, f), {}, objects_of, fixed) == ("not", "(u)")
    assert ground(("imply", u, s), {}, objects_of, fixed) is True
    assert ground(("imply", u, v), {}, objects_of, fixed) == ("imply", "(u)", "(v)")


def test_ground_with_static_atoms_keeps_only_undecided_quantifier_instances():
    fixed = {"(clear a)": True}.get
    assert ground(FORALL_CLEAR, {}, objects_of, fixed) == (
        "forall", "(forall (?z - block) (clear ?z))", (("?z = b", "(clear b)"),))
    assert ground(("exists", FORALL_CLEAR[1], FORALL_CLEAR[2]), {}, objects_of, fixed) is True
    assert ground(FORALL_CLEAR, {}, objects_of, {"(clear a)": True, "(clear b)": True}.get) is True
    assert ground(FORALL_CLEAR, {}, objects_of, {"(clear b)": False}.get) is False
    assert ground(("exists", FORALL_CLEAR[1], FORALL_CLEAR[2]), {}, objects_of,
                  {"(clear a)": False, "(clear b)": False}.get) is False
    assert ground(("forall", (("?r", "room"),), ("atom", "p", ("?r",))), {}, objects_of, lambda a: None) == (
        "forall", "(forall (?r - room) (p ?r))", (("?r = r1", "(p r1)"),))


def test_ground_leaves_the_outer_binding_unchanged():
    b = {"?y": "b"}
    ground(("forall", (("?x", "block"),), ON_XY), b, objects_of, lambda a: None)
    ground(("forall", (("?x", "block"),), ON_XY), b, objects_of)
    assert b == {"?y": "b"}


# ------------------------------------------------------------------------------------------ failures
def test_failures_is_empty_when_the_formula_holds():
    assert failures(("and", ("(p)", ("not", "(q)"))), {"(p)"}) == []
    assert failures(G_FORALL_CLEAR, {"(clear a)", "(clear b)"}) == []


def test_failures_names_each_false_literal_conjunct_by_conjunct():
    g = ("and", ("(p)", ("not", "(q)"), ("=", "a", "b"), ("not", ("=", "a", "a")), "(r)"))
    assert failures(g, {"(q)", "(r)"}) == [
        Failure("missing", "(p)", "(p)"),
        Failure("present", "(not (q))", "(q)"),
        Failure("equal", "(= a b)", "(= a b)"),
        Failure("distinct", "(not (= a a))", "(= a a)"),
    ]


def test_failures_of_a_disjunction_a_negated_formula_and_an_implication():
    assert failures(("or", ("(p)", "(q)")), set()) == [Failure("or", "(or (p) (q))", "(or (p) (q))", ("(p)", "(q)"))]
    assert failures(("not", ("and", ("(p)", "(q)"))), {"(p)", "(q)"}) == [
        Failure("not", "(not (and (p) (q)))", "(and (p) (q))")]
    assert failures(("imply", "(p)", ("and", ("(q)", "(r)"))), {"(p)", "(r)"}) == [
        Failure("imply", "(imply (p) (and (q) (r)))", "(imply (p) (and (q) (r)))",
                (Failure("missing", "(q)", "(q)"),), "(p)")]


def test_failures_of_quantifiers_name_the_first_false_instance():
    (f,) = failures(G_FORALL_CLEAR, {"(clear a)"})
    assert f == Failure("forall", "(forall (?z - block) (clear ?z)) with ?z = b: (clear b)",
                        "(forall (?z - block) (clear ?z))", (Failure("missing", "(clear b)", "(clear b)"),), "?z = b")
    assert failures(G_EXISTS_CLEAR, set()) == [
        Failure("exists", "(exists (?z - block) (clear ?z))", "(exists (?z - block) (clear ?z))")]


def test_a_failure_is_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        Failure("missing", "(p)").kind = "present"  # type: ignore[misc]


# ------------------------------------------------------------------------------------------ simplify
def test_simplify_decides_equalities_and_fixed_atoms():
    assert simplify(("=", "a", "a")) is True and simplify(("=", "a", "b")) is False
    assert simplify(("not", ("=", "a", "b"))) is True
    assert simplify("(p)") == "(p)" and simplify("(p)", {"(p)": False}.get) is False
    assert simplify(("and", ("(p)", ("=", "a", "a")))) == "(p)"
    assert simplify(("and", ("(p)", "(q)", ("=", "a", "a")))) == ("and", ("(p)", "(q)"))
    assert simplify(("and", ("(p)", ("=", "a", "b")))) is False
    assert simplify(("or", ("(p)", ("=", "a", "a")))) is True
    assert simplify(("or", (("=", "a", "b"),))) is False
    assert simplify(("not", "(p)")) == ("not", "(p)")


def test_simplify_an_implication():
    assert simplify(("imply", ("=", "a", "b"), "(p)")) is True
    assert simplify(("imply", "(p)", ("=", "a", "a"))) is True
    assert simplify(("imply", ("=", "a", "a"), "(p)")) == "(p)"
    assert simplify(("imply", "(p)", ("=", "a", "b"))) == ("not", "(p)")
    assert simplify(("imply", "(p)", "(q)")) == ("imply", "(p)", "(q)")


def test_simplify_keeps_the_undecided_instances_of_a_quantifier():
    fixed = {"(clear a)": True}.get
    assert simplify(G_FORALL_CLEAR, fixed) == ("forall", G_FORALL_CLEAR[1], (("?z = b", "(clear b)"),))
    assert simplify(G_EXISTS_CLEAR, fixed) is True
    assert simplify(G_FORALL_CLEAR, {"(clear a)": True, "(clear b)": True}.get) is True
    assert simplify(G_EXISTS_CLEAR, {"(clear a)": False, "(clear b)": False}.get) is False


# ------------------------------------------------------------------------------------------ literals
def test_conjunction_of_literals_splits_positive_and_negative_atoms():
    assert conjunction_of_literals("(p)") == (["(p)"], [])
    assert conjunction_of_literals(("not", "(p)")) == ([], ["(p)"])
    pos, neg = conjunction_of_literals(("and", ("(p)", ("and", (("not", "(q)"), "(r)")), G_FORALL_CLEAR)))
    assert sorted(pos) == ["(clear a)", "(clear b)", "(p)", "(r)"] and neg == ["(q)"]
    assert conjunction_of_literals(TRUE) == ([], [])


def test_conjunction_of_literals_is_none_for_anything_else():
    assert conjunction_of_literals(("or", ("(p)", "(q)"))) is None
    assert conjunction_of_literals(("and", ("(p)", ("not", ("and", ("(q)",)))))) is None
    assert conjunction_of_literals(("and", ("(p)", ("=", "a", "b")))) is None
    assert conjunction_of_literals(G_EXISTS_CLEAR) is None
    assert conjunction_of_literals(("imply", "(p)", "(q)")) is None


# ------------------------------------------------------------------------------------------ the walk
def test_lifted_leaves_tell_bound_variables_and_negative_occurrences():
    f = ("and", (ON_XY, ("not", ("=", "?x", "?y")),
                 ("forall", (("?z", "block"),), ("imply", ("atom", "on", ("?z", "?x")), ("not", ("not", CLEAR_X))))))
    assert lifted_leaves(f) == [
        (ON_XY, frozenset(), False),
        (("=", "?x", "?y"), frozenset(), True),
        (("atom", "on", ("?z", "?x")), frozenset({"?z"}), True),  # an implication's antecedent
        (CLEAR_X, frozenset({"?z"}), False),  # negated twice
    ]


def test_map_lifted_rebuilds_the_formula_with_each_leaf_replaced():
    f = ("or", (("not", ON_XY), ("exists", (("?z", "block"),), ("imply", CLEAR_X, ("=", "?x", "?z")))))

    def upper(node, bound, negated):
        return node if node[0] == "=" else ("atom", node[1].upper(), node[2])

    assert map_lifted(f, upper) == ("or", (("not", ("atom", "ON", ("?x", "?y"))),
                                          ("exists", (("?z", "block"),),
                                           ("imply", ("atom", "CLEAR", ("?x",)), ("=", "?x", "?z")))))


def test_lifted_predicates_literals_and_terms():
    f = ("and", (("not", ON_XY), ("=", "?x", "c"), ("forall", (("?z", "block"),), ("atom", "at", ("?z", "?w", "d")))))
    assert lifted_predicates(f) == [("on", True), ("at", False)]
    assert lifted_predicates(f, negated=True) == [("on", False), ("at", True)]  # under a negation itself
    out = [("x", False)]
    assert lifted_predicates(CLEAR_X, out=out) is out and out == [("x", False), ("clear", False)]
    assert lifted_literals(f) == [("on", ("?x", "?y")), ("at", ("?z", "?w", "d"))]
    assert lifted_terms(f) == ["?x", "?y", "?x", "c", "?w", "d"]  # ?z is bound by the forall


# ------------------------------------------------------------------------------------------ errors
@pytest.mark.parametrize("call, message", [
    (lambda: holds(("xor", "(p)", "(q)"), set()), "not a ground formula: ('xor', '(p)', '(q)')"),
    (lambda: render(("xor", "(p)", "(q)")), "not a ground formula: ('xor', '(p)', '(q)')"),
    (lambda: render_lifted(("xor",)), "not a lifted formula: ('xor',)"),
    (lambda: ground(("xor",), {}, objects_of), "not a lifted formula: ('xor',)"),
    (lambda: ground(("xor",), {}, objects_of, lambda a: None), "not a lifted formula: ('xor',)"),
    (lambda: map_lifted(("xor",), lambda n, b, g: n), "not a lifted formula: ('xor',)"),
], ids=["holds", "render", "render_lifted", "ground", "ground_with_static_atoms", "map_lifted"])
def test_a_node_of_no_known_operator_is_refused_naming_it(call, message):
    with pytest.raises(ValueError) as ei:
        call()
    assert str(ei.value) == message
