# Gripper (IPC-1998): one robot (robot1) with two grippers (left, right), two rooms, N balls.
# The PDDL is domain.pddl; this file is everything else. Written as data only: no Python.
name: gripper
version: 1
description: >
  A robot with two grippers, left and right, carries N balls between two rooms; each gripper holds one
  ball. move takes two arguments (from, to); pick and drop take three (ball, room, gripper). The robot
  and the grippers are domain constants.
pddl: domain.pddl
objects:
  room: {prefix: room, count: 2}
  ball: {prefix: ball, count: n}
# Facts of every initial state, before the generator's: both grippers start empty.
static_init: ["(free left)", "(free right)"]
task_text:
  intro: "I have {n} balls within 2 rooms and a robot with two grippers, left and right. Each gripper can hold one ball."
  init_intro: "Initially:"
  init:
    free: "The {0} gripper is empty."
    robot-at: "Robot is in {1}."
    at: "Ball {0} is in {1}."
    carry: "The {1} gripper is holding {0}."
  goal_intro: "Your goal is to move the balls to specific rooms: "
  goal:
    at: "{0} in {1}"
inverse:
  move: {action: move, args: [1, 0]}
  pick: {action: drop, args: [0, 1, 2]}
  drop: {action: pick, args: [0, 1, 2]}
generator:
  kind: placement
  # the largest n accepted (ip-generate, ip-run): reference plans are optimal A* plans, exponential in n;
  # 5 problems at n=11 took 10 s of CPU, at n=12 15 s, on the 2-core dev machine
  max_n: 11
  item_type: ball
  item_predicate: at
  location_type: room
  agents: {robot1: robot-at}
# External-validator messages (ip_runtime.external_validator): per action, the first rule whose `when`
# precondition the step violates (and whose lookups all find an atom) wins, so rules go by priority.
feedback:
  - action: pick
    when: "(free ?g)"
    lookup: {held: "(carry ?held ?g)"}
    message: "Step {step} {action} is wrong: the {g} gripper is already holding {held}. Drop {held} first, or pick with the other gripper."
  - action: pick
    when: "(robot-at robot1 ?room)"
    lookup: {here: "(robot-at robot1 ?here)"}
    message: "Step {step} {action} is wrong: the robot is in {here}, not in {room}. Move it first with (move {here} {room})."
  - action: pick
    when: "(at ?b ?room)"
    lookup: {by: "(carry ?b ?by)"}
    message: "Step {step} {action} is wrong: {b} is already held by the {by} gripper."
  - action: pick
    when: "(at ?b ?room)"
    lookup: {where: "(at ?b ?where)"}
    message: "Step {step} {action} is wrong: {b} is in {where}, not in {room}. Go to {where} to pick it."
  - action: drop
    when: "(carry ?b ?g)"
    lookup: {other: "(carry ?b ?other)"}
    message: "Step {step} {action} is wrong: {b} is held by the {other} gripper, not the {g} gripper. Drop it with (drop {b} {room} {other})."
  - action: drop
    when: "(carry ?b ?g)"
    lookup: {held: "(carry ?held ?g)"}
    message: "Step {step} {action} is wrong: the {g} gripper is holding {held}, not {b}. Drop {held} instead."
  - action: drop
    when: "(carry ?b ?g)"
    message: "Step {step} {action} is wrong: the {g} gripper is empty, it is not holding {b}. Pick {b} up before dropping it."
  - action: drop
    when: "(robot-at robot1 ?room)"
    lookup: {here: "(robot-at robot1 ?here)"}
    message: "Step {step} {action} is wrong: the robot is in {here}, not in {room}. Move it first with (move {here} {room})."
  - action: move
    when: "(robot-at robot1 ?from)"
    lookup: {here: "(robot-at robot1 ?here)"}
    message: "Step {step} {action} is wrong: the robot is in {here}, not in {from}. Move from {here} instead."
goal_feedback:
  - when: "(at ?b ?room)"
    message: "The goal is not reached: {b} should be in {room}."
