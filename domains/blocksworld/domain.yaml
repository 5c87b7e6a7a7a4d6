# Blocksworld: N blocks, one arm. The PDDL is domain.pddl; this file is everything else.
name: blocksworld
version: 1
description: >
  N blocks on a table and one robot arm that moves one block at a time. The goal is always a single
  tower of all N blocks in a given order (ISR-LLM's generator).
pddl: domain.pddl
objects:
  block: {prefix: b, count: n}
static_init: ["(arm-empty)"]
task_text:
  intro: "I have {n} blocks."
  init_intro: "Initially:"
  init:
    on-table: "Block {0} is on the table."
    "on": "Block {0} is on top of block {1}."
    clear: "Block {0} is clear."
    arm-empty: "The robot arm is empty."
    holding: "The robot arm is holding block {0}."
  goal_intro: "Your goal is to move the blocks such that they are stacked in the order: "
  goal:
    "on": "{0} on {1}"
    on-table: "{0} on table"
inverse:
  pickup: {action: putdown, args: [0]}
  putdown: {action: pickup, args: [0]}
  stack: {action: unstack, args: [0, 1]}
  unstack: {action: stack, args: [0, 1]}
generator:
  kind: towers
  # the largest n accepted (ip-generate, ip-run): reference plans are optimal A* plans, exponential in n;
  # 20 problems at n=7 took 34 s of CPU on the 2-core dev machine; 5 at n=8 over a minute
  max_n: 7
  type: block
# External-validator messages (ip_runtime.external_validator): per action, the first rule whose `when`
# precondition the step violates (and whose lookups all find an atom) wins, so rules go by priority.
feedback:
  - action: pickup
    when: "(arm-empty)"
    lookup: {held: "(holding ?held)"}
    message: "Step {step} {action} is wrong: the arm is already holding {held}. Put {held} down first with (putdown {held}), or stack it."
  - action: pickup
    when: "(clear ?ob)"
    lookup: {top: "(on ?top ?ob)"}
    message: "Step {step} {action} is wrong: {ob} is not clear, {top} is on top of it. Unstack {top} first."
  - action: pickup
    when: "(on-table ?ob)"
    lookup: {under: "(on ?ob ?under)"}
    message: "Step {step} {action} is wrong: {ob} is on {under}, not on the table. Use (unstack {ob} {under}) instead."
  - action: unstack
    when: "(arm-empty)"
    lookup: {held: "(holding ?held)"}
    message: "Step {step} {action} is wrong: the arm is already holding {held}. Put {held} down first with (putdown {held}), or stack it."
  - action: unstack
    when: "(clear ?ob)"
    lookup: {top: "(on ?top ?ob)"}
    message: "Step {step} {action} is wrong: {ob} is not clear, {top} is on top of it. Unstack {top} first."
  - action: unstack
    when: "(on ?ob ?underob)"
    lookup: {under: "(on ?ob ?under)"}
    message: "Step {step} {action} is wrong: {ob} is on {under}, not on {underob}. Use (unstack {ob} {under}) instead."
  - action: unstack
    when: "(on ?ob ?underob)"
    message: "Step {step} {action} is wrong: {ob} is on the table, not on {underob}. Use (pickup {ob}) instead."
  - action: putdown
    when: "(holding ?ob)"
    lookup: {held: "(holding ?held)"}
    message: "Step {step} {action} is wrong: the arm is holding {held}, not {ob}. Put down {held} instead, or pick up {ob} first."
  - action: putdown
    when: "(holding ?ob)"
    message: "Step {step} {action} is wrong: the arm is empty, it is not holding {ob}. Pick up or unstack {ob} before putting it down."
  - action: stack
    when: "(holding ?ob)"
    lookup: {held: "(holding ?held)"}
    message: "Step {step} {action} is wrong: the arm is holding {held}, not {ob}. Stack {held}, or put it down and pick up {ob} first."
  - action: stack
    when: "(holding ?ob)"
    message: "Step {step} {action} is wrong: the arm is empty, it is not holding {ob}. Pick up or unstack {ob} before stacking it."
  - action: stack
    when: "(clear ?underob)"
    lookup: {top: "(on ?top ?underob)"}
    message: "Step {step} {action} is wrong: {underob} is not clear, {top} is on top of it. Move {top} away first."
goal_feedback:
  - when: "(on-table ?x)"
    message: "The goal is not reached: {x} should be on the table at the bottom of the tower."
  - when: "(on ?x ?y)"
    message: "The goal is not reached: {x} should be on top of {y}."
