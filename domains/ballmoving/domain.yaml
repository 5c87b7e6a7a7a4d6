# Ballmoving: one robot (robot1), four fully connected rooms, N balls, one ball carried at a time.
name: ballmoving
version: 1
description: >
  A robot with one gripper moves N balls between four fully connected rooms. pick and drop take two
  arguments (ball, room), the robot being the domain constant robot1; move takes three.
pddl: domain.pddl
objects:
  room: {prefix: room, count: 4}
  ball: {prefix: ball, count: n}
static_init: ["(arm-empty)"]
task_text:
  intro: "I have {n} balls within 4 rooms."
  init_intro: "Initially:"
  init:
    robot-at: "Robot is in {1}."
    at: "Ball {0} is in {1}."
    arm-empty: "The robot arm is empty."
    carry: "The robot is carrying {1}."
  goal_intro: "Your goal is to move the balls to specific rooms: "
  goal:
    at: "{0} in {1}"
inverse:
  move: {action: move, args: [0, 2, 1]}
  pick: {action: drop, args: [0, 1]}
  drop: {action: pick, args: [0, 1]}
generator:
  kind: placement
  # the largest n accepted (ip-generate, ip-run): reference plans are optimal A* plans, exponential in n;
  # 20 problems at n=7 took 36 s of CPU on the 2-core dev machine; 5 at n=8 over a minute
  max_n: 7
  item_type: ball
  item_predicate: at
  location_type: room
  agents: {robot1: robot-at}
# External-validator messages (ip_runtime.external_validator): per action, the first rule whose `when`
# precondition the step violates (and whose lookups all find an atom) wins, so rules go by priority.
feedback:
  - action: pick
    when: "(arm-empty)"
    lookup: {held: "(carry robot1 ?held)"}
    message: "Step {step} {action} is wrong: the robot is already carrying {held}. Drop {held} first."
  - action: pick
    when: "(robot-at robot1 ?room)"
    lookup: {here: "(robot-at robot1 ?here)"}
    message: "Step {step} {action} is wrong: the robot is in {here}, not in {room}. Move it first with (move robot1 {here} {room})."
  - action: pick
    when: "(at ?b ?room)"
    lookup: {where: "(at ?b ?where)"}
    message: "Step {step} {action} is wrong: {b} is in {where}, not in {room}. Go to {where} to pick it."
  - action: drop
    when: "(carry robot1 ?b)"
    lookup: {held: "(carry robot1 ?held)"}
    message: "Step {step} {action} is wrong: the robot is carrying {held}, not {b}. Drop {held} instead."
  - action: drop
    when: "(carry robot1 ?b)"
    message: "Step {step} {action} is wrong: the robot is not carrying anything. Pick {b} up before dropping it."
  - action: drop
    when: "(robot-at robot1 ?room)"
    lookup: {here: "(robot-at robot1 ?here)"}
    message: "Step {step} {action} is wrong: the robot is in {here}, not in {room}. Move it first with (move robot1 {here} {room})."
  - action: move
    when: "(robot-at ?r ?from)"
    lookup: {here: "(robot-at ?r ?here)"}
    message: "Step {step} {action} is wrong: {r} is in {here}, not in {from}. Move from {here} instead."
goal_feedback:
  - when: "(at ?b ?room)"
    message: "The goal is not reached: {b} should be in {room}."
