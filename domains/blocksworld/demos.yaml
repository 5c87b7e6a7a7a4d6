# Few-shot demos for each reasoning step (written for this project). A 2-block world keeps them short.
translate:
  - task: "I have 2 blocks. Initially: Block b1 is on the table. Block b2 is on top of block b1. Block b2 is clear. The robot arm is empty. Your goal is to move the blocks such that they are stacked in the order: b1 on b2, b2 on table."
    feedback: ""
    init: ["(arm-empty)", "(clear b2)", "(on b2 b1)", "(on-table b1)"]
    goal: ["(on b1 b2)", "(on-table b2)"]
plan_next:
  - goal: ["(on b1 b2)", "(on-table b2)"]
    current_state: ["(arm-empty)", "(clear b2)", "(on b2 b1)", "(on-table b1)"]
    previous_actions: []
    action: "(unstack b2 b1)"
    next_state: ["(clear b1)", "(holding b2)", "(on-table b1)"]
replan_next:
  - goal: ["(on b1 b2)", "(on-table b2)"]
    current_state: ["(arm-empty)", "(clear b2)", "(on b2 b1)", "(on-table b1)"]
    previous_actions: []
    feedback: "Step 1 (pickup b2) is wrong: b2 is on b1, not on the table."
    action: "(unstack b2 b1)"
    next_state: ["(clear b1)", "(holding b2)", "(on-table b1)"]
plan_whole:
  - goal: ["(on b1 b2)", "(on-table b2)"]
    current_state: ["(arm-empty)", "(clear b2)", "(on b2 b1)", "(on-table b1)"]
    previous_actions: []
    plan:
      - {action: "(unstack b2 b1)", state: ["(clear b1)", "(holding b2)", "(on-table b1)"]}
      - {action: "(putdown b2)", state: ["(arm-empty)", "(clear b1)", "(clear b2)", "(on-table b1)", "(on-table b2)"]}
      - {action: "(pickup b1)", state: ["(clear b2)", "(holding b1)", "(on-table b2)"]}
      - {action: "(stack b1 b2)", state: ["(arm-empty)", "(clear b1)", "(on b1 b2)", "(on-table b2)"]}
verify_state:
  - current_state: ["(arm-empty)", "(clear b2)", "(on b2 b1)", "(on-table b1)"]
    action: "(unstack b2 b1)"
    claimed_state: ["(clear b1)", "(holding b2)", "(on-table b1)"]
    resulting_state: ["(clear b1)", "(holding b2)", "(on-table b1)"]
    state_correct: true
invert_action:
  - action: "(unstack b2 b1)"
    resulting_state: ["(clear b1)", "(holding b2)", "(on-table b1)"]
    inverse_action: "(stack b2 b1)"
    inverted_state: ["(arm-empty)", "(clear b2)", "(on b2 b1)", "(on-table b1)"]
diff_states:
  - current_state: ["(arm-empty)", "(clear b2)", "(on b2 b1)", "(on-table b1)"]
    inverted_state: ["(arm-empty)", "(clear b1)", "(clear b2)", "(on-table b1)", "(on-table b2)"]
    difference: ["(clear b1)", "(on b2 b1)", "(on-table b2)"]
verdict:
  - current_state: ["(arm-empty)", "(clear b2)", "(on b2 b1)", "(on-table b1)"]
    action: "(pickup b2)"
    state_correct: false
    difference: ["(clear b1)", "(on b2 b1)", "(on-table b2)"]
    feasible: false
    reason: "b2 is on b1, not on the table, so it cannot be picked up; unstack it from b1 instead."
check_goal:
  - goal: ["(on b1 b2)", "(on-table b2)"]
    final_state: ["(arm-empty)", "(clear b1)", "(on b1 b2)", "(on-table b2)"]
    goal_reached: true
    reason: "ok"
standard_validate:
  - current_state: ["(arm-empty)", "(clear b2)", "(on b2 b1)", "(on-table b1)"]
    action: "(pickup b2)"
    resulting_state: ["(clear b1)", "(holding b2)", "(on-table b1)"]
    feasible: false
    reason: "b2 is not on the table."
inverse_validate:
  - current_state: ["(arm-empty)", "(clear b2)", "(on b2 b1)", "(on-table b1)"]
    action: "(pickup b2)"
    claimed_state: ["(clear b1)", "(holding b2)", "(on-table b1)"]
    resulting_state: ["(clear b1)", "(holding b2)", "(on-table b1)"]
    state_correct: false
    inverse_action: "(putdown b2)"
    inverted_state: ["(arm-empty)", "(clear b1)", "(clear b2)", "(on-table b1)", "(on-table b2)"]
    difference: ["(clear b1)", "(on b2 b1)", "(on-table b2)"]
    feasible: false
    reason: "b2 is on b1, not on the table, so it cannot be picked up; unstack it from b1 instead."
