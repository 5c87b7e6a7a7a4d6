# Cooking: N pots, six ingredients, one arm; recipes say exactly what each pot must contain.
name: cooking
version: 1
description: >
  A robot arm adds ingredients to N pots following recipes. Each ingredient can be picked only once;
  a held ingredient can be added to several pots. Success is an exact match of every pot's contents:
  an extra ingredient in a pot is a failure, so goals carry negative literals.
pddl: domain.pddl
objects:
  pot: {prefix: pot, count: n}
  ingredient: {prefix: ingredient, count: 6}
static_init: ["(arm-empty)"]
task_text:
  intro: "I have {n} pots and 6 different ingredients. Each ingredient can only be picked up once."
  init_intro: "Initially:"
  init:
    arm-empty: "The robot arm is empty and all pots are empty."
    contain: "{0} contains {1}."
    holding: "The robot arm is holding {0}."
    picked: "{0} has already been picked."
  goal_intro: "Your goal is to add ingredients to pots by following the recipes: "
  goal:
    contain: {template: "{0} contains {1}", group_by: 0, join: ", "}
  goal_outro: "Each pot must contain exactly the listed ingredients and nothing else."
# pick's effect (picked ?i) is irreversible and add has no physical inverse, so the validator reasons
# with virtual actions that exist only to undo: they never appear in a plan.
inverse:
  pick: {action: unpick, args: [0]}
  putdown: {action: regrasp, args: [0]}
  add: {action: remove, args: [0, 1]}
virtual_actions:
  unpick:
    description: "put the held ingredient back as if it had never been picked"
    parameters: ["?i - ingredient"]
    precondition: ["(holding ?i)", "(picked ?i)"]
    add: ["(arm-empty)"]
    delete: ["(holding ?i)", "(picked ?i)"]
  regrasp:
    description: "take back into the empty arm the ingredient just put down"
    parameters: ["?i - ingredient"]
    precondition: ["(arm-empty)", "(picked ?i)"]
    add: ["(holding ?i)"]
    delete: ["(arm-empty)"]
  remove:
    description: "take the ingredient just added back out of the pot"
    parameters: ["?i - ingredient", "?p - pot"]
    precondition: ["(contain ?p ?i)", "(holding ?i)"]
    delete: ["(contain ?p ?i)"]
generator:
  kind: recipes
  # the largest n accepted (ip-generate, ip-run): reference plans are optimal A* plans, exponential in n;
  # 5 problems at n=12 took 8 s of CPU on the 2-core dev machine
  max_n: 12
  container_type: pot
  item_type: ingredient
  predicate: contain
  min_items: 2
  max_items: 4
# External-validator messages (ip_runtime.external_validator): per action, the first rule whose `when`
# precondition the step violates (and whose lookups all find an atom) wins, so rules go by priority.
feedback:
  - action: pick
    when: "(not (picked ?i))"
    message: "Step {step} {action} is wrong: {i} has already been picked once and cannot be picked again. Add it to every pot that needs it while holding it."
  - action: pick
    when: "(arm-empty)"
    lookup: {held: "(holding ?held)"}
    message: "Step {step} {action} is wrong: the arm is already holding {held}. Put {held} down first (putdown {held})."
  - action: putdown
    when: "(holding ?i)"
    lookup: {held: "(holding ?held)"}
    message: "Step {step} {action} is wrong: the arm is holding {held}, not {i}. Put down {held} instead."
  - action: putdown
    when: "(holding ?i)"
    message: "Step {step} {action} is wrong: the arm is empty, it is not holding {i}."
  - action: add
    when: "(holding ?i)"
    lookup: {held: "(holding ?held)"}
    message: "Step {step} {action} is wrong: the arm is holding {held}, not {i}. Put {held} down and pick {i} up before adding it."
  - action: add
    when: "(holding ?i)"
    message: "Step {step} {action} is wrong: the arm is empty, it is not holding {i}. Pick {i} up before adding it."
goal_feedback:
  - when: "(contain ?p ?i)"
    message: "The goal is not reached: {p} should contain {i} but does not."
  - when: "(not (contain ?p ?i))"
    message: "The goal is not reached: {p} contains {i}, which its recipe does not list."
