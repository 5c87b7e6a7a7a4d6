# A few lines: objects, inverse map (inflate gets a virtual inverse), task text and demos are derived.
name: tyreworld
task_text:
  init:
    in: "The {0} is in the {1}."
    have: "You have the {0}."
  goal:
    in: "the {0} is back in the {1}"
    inflated: "{0} is inflated"
