; Cooking: one arm, N pots, six ingredients, recipes say which ingredients go into which pot.
; - Each ingredient can be picked only once (ISR-LLM's task text and simulator; missing from its PDDL):
;   modelled by (picked ?i), set by pick and required absent by it.
; - A held ingredient can be added to several pots.
; - Success is an exact match of pot contents: problem goals list the required (contain ?p ?i) atoms and
;   the forbidden ones as negative literals.
; - ISR-LLM's (pot-empty ?p) is left out: no action requires it, it is derivable (a pot is empty iff it
;   contains nothing), and it would make add impossible to invert in STRIPS.
; - add has no physical inverse. The validator reasons with a virtual inverse (remove ?i ?p), defined
;   in domain.yaml (virtual_actions), which deletes (contain ?p ?i); it is not an action of this domain
;   and never appears in a plan.
; Inverses: pick <-> putdown (same ingredient); add -> remove (virtual).
(define (domain cooking)
  (:requirements :strips :typing :negative-preconditions)
  (:types pot ingredient)
  (:predicates
    (arm-empty)
    (holding ?i - ingredient)
    (contain ?p - pot ?i - ingredient)
    (picked ?i - ingredient))

  (:action pick
    :parameters (?i - ingredient)
    :precondition (and (arm-empty) (not (picked ?i)))
    :effect (and (holding ?i) (picked ?i) (not (arm-empty))))

  (:action putdown
    :parameters (?i - ingredient)
    :precondition (holding ?i)
    :effect (and (arm-empty) (not (holding ?i))))

  (:action add
    :parameters (?i - ingredient ?p - pot)
    :precondition (holding ?i)
    :effect (contain ?p ?i)))
