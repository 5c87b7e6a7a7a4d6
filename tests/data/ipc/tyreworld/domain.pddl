; Tyreworld (IPC-2000 style, typed STRIPS), written for this project from the published domain: fix a
; flat tyre with a wrench, a jack and a pump kept in the boot. The tools are domain constants, named in
; preconditions. inflate has no inverse action: the inverse map gets a virtual one.
(define (domain tyreworld)
  (:requirements :strips :typing)
  (:types tool wheel nut - obj
          obj hub container - object)
  (:constants wrench jack pump - tool)
  (:predicates (open ?x - container) (closed ?x - container) (unlocked ?x - container)
               (have ?x - obj) (in ?x - obj ?y - container)
               (loose ?x - nut ?y - hub) (tight ?x - nut ?y - hub)
               (on-ground ?y - hub) (not-on-ground ?y - hub)
               (fastened ?y - hub) (unfastened ?y - hub) (free ?y - hub)
               (on ?x - wheel ?y - hub)
               (inflated ?x - wheel) (not-inflated ?x - wheel) (intact ?x - wheel))

  (:action open
   :parameters (?x - container)
   :precondition (and (unlocked ?x) (closed ?x))
   :effect (and (open ?x) (not (closed ?x))))

  (:action close
   :parameters (?x - container)
   :precondition (open ?x)
   :effect (and (closed ?x) (not (open ?x))))

  (:action fetch
   :parameters (?x - obj ?y - container)
   :precondition (and (in ?x ?y) (open ?y))
   :effect (and (have ?x) (not (in ?x ?y))))

  (:action put-away
   :parameters (?x - obj ?y - container)
   :precondition (and (have ?x) (open ?y))
   :effect (and (in ?x ?y) (not (have ?x))))

  (:action loosen
   :parameters (?x - nut ?y - hub)
   :precondition (and (have wrench) (tight ?x ?y) (on-ground ?y))
   :effect (and (loose ?x ?y) (not (tight ?x ?y))))

  (:action tighten
   :parameters (?x - nut ?y - hub)
   :precondition (and (have wrench) (loose ?x ?y) (on-ground ?y))
   :effect (and (tight ?x ?y) (not (loose ?x ?y))))

  (:action jack-up
   :parameters (?y - hub)
   :precondition (and (on-ground ?y) (have jack))
   :effect (and (not-on-ground ?y) (not (on-ground ?y)) (not (have jack))))

  (:action jack-down
   :parameters (?y - hub)
   :precondition (not-on-ground ?y)
   :effect (and (on-ground ?y) (have jack) (not (not-on-ground ?y))))

  (:action undo
   :parameters (?x - nut ?y - hub)
   :precondition (and (not-on-ground ?y) (fastened ?y) (have wrench) (loose ?x ?y))
   :effect (and (have ?x) (unfastened ?y) (not (fastened ?y)) (not (loose ?x ?y))))

  (:action do-up
   :parameters (?x - nut ?y - hub)
   :precondition (and (have wrench) (unfastened ?y) (not-on-ground ?y) (have ?x))
   :effect (and (loose ?x ?y) (fastened ?y) (not (unfastened ?y)) (not (have ?x))))

  (:action remove-wheel
   :parameters (?x - wheel ?y - hub)
   :precondition (and (not-on-ground ?y) (on ?x ?y) (unfastened ?y))
   :effect (and (have ?x) (free ?y) (not (on ?x ?y))))

  (:action put-on-wheel
   :parameters (?x - wheel ?y - hub)
   :precondition (and (have ?x) (free ?y) (unfastened ?y) (not-on-ground ?y))
   :effect (and (on ?x ?y) (not (have ?x)) (not (free ?y))))

  (:action inflate
   :parameters (?x - wheel)
   :precondition (and (have pump) (not-inflated ?x) (intact ?x))
   :effect (and (inflated ?x) (not (not-inflated ?x)))))
