; Ballmoving: one robot with one gripper, four fully connected rooms.
; pick/drop take two arguments (ball, room) as in the paper's prompts; the robot is the domain
; constant robot1, so the two-argument form is valid PDDL. move takes three: (move robot1 from to).
; Inverses: pick <-> drop (same ball and room); move r a b <-> move r b a.
(define (domain ballmoving)
  (:requirements :strips :typing)
  (:types robot room ball)
  (:constants robot1 - robot)
  (:predicates
    (robot-at ?r - robot ?x - room)
    (at ?b - ball ?x - room)
    (arm-empty)
    (carry ?r - robot ?b - ball))

  (:action move
    :parameters (?r - robot ?from - room ?to - room)
    :precondition (robot-at ?r ?from)
    :effect (and (robot-at ?r ?to) (not (robot-at ?r ?from))))

  (:action pick
    :parameters (?b - ball ?room - room)
    :precondition (and (at ?b ?room) (robot-at robot1 ?room) (arm-empty))
    :effect (and (carry robot1 ?b) (not (arm-empty)) (not (at ?b ?room))))

  (:action drop
    :parameters (?b - ball ?room - room)
    :precondition (and (carry robot1 ?b) (robot-at robot1 ?room))
    :effect (and (arm-empty) (at ?b ?room) (not (carry robot1 ?b)))))
