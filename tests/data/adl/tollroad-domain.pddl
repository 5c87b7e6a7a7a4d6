; Toy domain with action costs (written for the tests).
(define (domain tollroad)
  (:requirements :typing :action-costs)
  (:types city)
  (:predicates (at ?c - city) (road ?a ?b - city) (visited ?c - city))
  (:functions (total-cost) - number (toll ?a ?b - city) - number)
  (:action drive
    :parameters (?a ?b - city)
    :precondition (and (at ?a) (road ?a ?b))
    :effect (and (not (at ?a)) (at ?b) (visited ?b) (increase (total-cost) (toll ?a ?b))))
  (:action rest
    :parameters (?a - city)
    :precondition (at ?a)
    :effect (increase (total-cost) 1))
)
