; Toy ADL domain (written for the tests): every construct of the classical fragment but :derived.
; It declares no :disjunctive-preconditions etc. and lists `object` among its types on purpose.
(define (domain Rooms-ADL)
  (:requirements :strips :typing)
  (:types room object robot ball - object)
  (:constants hall - room)
  (:predicates (at ?r - robot ?x - room) (in ?b - ball ?x - room) (carry ?r - robot ?b - ball)
               (lit ?x - room) (connected ?x ?y - room) (clean ?x - room) (painted ?b - ball))
  (:action move
    :parameters (?r - robot ?from ?to - room)
    :precondition (and (at ?r ?from) (not (= ?from ?to)) (or (connected ?from ?to) (connected ?to ?from)))
    :effect (and (not (at ?r ?from)) (at ?r ?to)
                 (forall (?b - ball) (when (carry ?r ?b) (and (not (in ?b ?from)) (in ?b ?to))))))
  (:action pick
    :parameters (?r - robot ?b - ball ?x - room)
    :precondition (and (at ?r ?x) (in ?b ?x) (forall (?c - ball) (not (carry ?r ?c))))
    :effect (carry ?r ?b))
  (:action drop
    :parameters (?r - robot ?b - ball)
    :precondition (carry ?r ?b)
    :effect (not (carry ?r ?b)))
  (:action switch
    :parameters (?r - robot ?x - room)
    :precondition (and (at ?r ?x) (imply (lit ?x) (clean ?x)))
    :effect (and (when (lit ?x) (not (lit ?x))) (when (not (lit ?x)) (lit ?x))))
  (:action sweep
    :parameters (?r - robot)
    :precondition (exists (?x - room) (and (at ?r ?x) (lit ?x)))
    :effect (forall (?x - room) (when (at ?r ?x) (clean ?x))))
  (:action paint-all
    :parameters (?r - robot ?x - room)
    :precondition (and (at ?r ?x) (= ?x hall))
    :effect (and (forall (?b - ball) (when (and (in ?b ?x) (not (carry ?r ?b))) (painted ?b)))
                 (forall (?y - room) (when (lit ?y) (not (lit ?y))))))
)
