; Gripper (IPC-1998, typed): one robot with two grippers, left and right, carries N balls between two
; rooms. The robot is the domain constant robot1 and the grippers the constants left and right, so
; problems only declare rooms and balls. move takes two arguments (from, to), pick and drop three
; (ball, room, gripper), as in the IPC domain.
; Inverses: pick <-> drop (same ball, room and gripper); move a b <-> move b a.
(define (domain gripper)
  (:requirements :strips :typing)
  (:types robot room ball gripper)
  (:constants
    robot1 - robot
    left right - gripper)
  (:predicates
    (robot-at ?r - robot ?x - room)
    (at ?b - ball ?x - room)
    (free ?g - gripper)
    (carry ?b - ball ?g - gripper))

  (:action move
    :parameters (?from - room ?to - room)
    :precondition (robot-at robot1 ?from)
    :effect (and (robot-at robot1 ?to) (not (robot-at robot1 ?from))))

  (:action pick
    :parameters (?b - ball ?room - room ?g - gripper)
    :precondition (and (at ?b ?room) (robot-at robot1 ?room) (free ?g))
    :effect (and (carry ?b ?g) (not (at ?b ?room)) (not (free ?g))))

  (:action drop
    :parameters (?b - ball ?room - room ?g - gripper)
    :precondition (and (carry ?b ?g) (robot-at robot1 ?room))
    :effect (and (at ?b ?room) (free ?g) (not (carry ?b ?g)))))
