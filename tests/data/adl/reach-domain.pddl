; Toy domain with stratified derived predicates (written for the tests).
(define (domain reach)
  (:requirements :strips :typing :derived-predicates :negative-preconditions)
  (:types node)
  (:predicates (edge ?a ?b - node) (open ?a - node) (source ?a - node) (reach ?a - node) (cut ?a - node))
  (:derived (reach ?a - node) (or (source ?a) (exists (?b - node) (and (reach ?b) (edge ?b ?a) (open ?a)))))
  (:derived (cut ?a - node) (and (open ?a) (not (reach ?a))))
  (:action toggle-on
    :parameters (?a - node)
    :precondition (not (open ?a))
    :effect (open ?a))
  (:action toggle-off
    :parameters (?a - node)
    :precondition (and (open ?a) (not (source ?a)))
    :effect (not (open ?a)))
)
