# Few-shot demos for each reasoning step (written for this project). Two balls, both carried at once.
translate:
  - task: "I have 2 balls within 2 rooms and a robot with two grippers, left and right. Each gripper can hold one ball. Initially: The left gripper is empty. The right gripper is empty. Robot is in room1. Ball ball1 is in room1. Ball ball2 is in room1. Your goal is to move the balls to specific rooms: ball1 in room2 and ball2 in room2."
    feedback: ""
    init: ["(at ball1 room1)", "(at ball2 room1)", "(free left)", "(free right)", "(robot-at robot1 room1)"]
    goal: ["(at ball1 room2)", "(at ball2 room2)"]
plan_next:
  - goal: ["(at ball1 room2)", "(at ball2 room2)"]
    current_state: ["(at ball1 room1)", "(at ball2 room1)", "(free left)", "(free right)", "(robot-at robot1 room1)"]
    previous_actions: []
    action: "(pick ball1 room1 left)"
    next_state: ["(at ball2 room1)", "(carry ball1 left)", "(free right)", "(robot-at robot1 room1)"]
replan_next:
  - goal: ["(at ball1 room2)", "(at ball2 room2)"]
    current_state: ["(at ball2 room1)", "(carry ball1 left)", "(free right)", "(robot-at robot1 room1)"]
    previous_actions: ["(pick ball1 room1 left)"]
    feedback: "Step 2 (pick ball2 room1 left) is wrong: the left gripper is already holding ball1. Drop ball1 first, or pick with the other gripper."
    action: "(pick ball2 room1 right)"
    next_state: ["(carry ball1 left)", "(carry ball2 right)", "(robot-at robot1 room1)"]
plan_whole:
  - goal: ["(at ball1 room2)", "(at ball2 room2)"]
    current_state: ["(at ball1 room1)", "(at ball2 room1)", "(free left)", "(free right)", "(robot-at robot1 room1)"]
    previous_actions: []
    plan:
      - {action: "(pick ball1 room1 left)", state: ["(at ball2 room1)", "(carry ball1 left)", "(free right)", "(robot-at robot1 room1)"]}
      - {action: "(pick ball2 room1 right)", state: ["(carry ball1 left)", "(carry ball2 right)", "(robot-at robot1 room1)"]}
      - {action: "(move room1 room2)", state: ["(carry ball1 left)", "(carry ball2 right)", "(robot-at robot1 room2)"]}
      - {action: "(drop ball1 room2 left)", state: ["(at ball1 room2)", "(carry ball2 right)", "(free left)", "(robot-at robot1 room2)"]}
      - {action: "(drop ball2 room2 right)", state: ["(at ball1 room2)", "(at ball2 room2)", "(free left)", "(free right)", "(robot-at robot1 room2)"]}
verify_state:
  - current_state: ["(at ball1 room1)", "(at ball2 room1)", "(free left)", "(free right)", "(robot-at robot1 room1)"]
    action: "(pick ball1 room1 left)"
    claimed_state: ["(at ball2 room1)", "(carry ball1 left)", "(free right)", "(robot-at robot1 room1)"]
    resulting_state: ["(at ball2 room1)", "(carry ball1 left)", "(free right)", "(robot-at robot1 room1)"]
    state_correct: true
invert_action:
  - action: "(pick ball1 room1 left)"
    resulting_state: ["(at ball2 room1)", "(carry ball1 left)", "(free right)", "(robot-at robot1 room1)"]
    inverse_action: "(drop ball1 room1 left)"
    inverted_state: ["(at ball1 room1)", "(at ball2 room1)", "(free left)", "(free right)", "(robot-at robot1 room1)"]
diff_states:
  - current_state: ["(at ball2 room1)", "(carry ball1 left)", "(free right)", "(robot-at robot1 room1)"]
    inverted_state: ["(at ball2 room1)", "(carry ball1 left)", "(free left)", "(free right)", "(robot-at robot1 room1)"]
    difference: ["(free left)"]
verdict:
  - current_state: ["(at ball2 room1)", "(carry ball1 left)", "(free right)", "(robot-at robot1 room1)"]
    action: "(pick ball2 room1 left)"
    state_correct: false
    difference: ["(free left)"]
    feasible: false
    reason: "the left gripper holds ball1 and is not free; pick ball2 with the right gripper."
check_goal:
  - goal: ["(at ball1 room2)", "(at ball2 room2)"]
    final_state: ["(at ball1 room2)", "(at ball2 room2)", "(free left)", "(free right)", "(robot-at robot1 room2)"]
    goal_reached: true
    reason: "ok"
standard_validate:
  - current_state: ["(at ball2 room1)", "(carry ball1 left)", "(free right)", "(robot-at robot1 room1)"]
    action: "(pick ball2 room1 left)"
    resulting_state: ["(carry ball1 left)", "(carry ball2 left)", "(free right)", "(robot-at robot1 room1)"]
    feasible: false
    reason: "the left gripper already holds ball1."
inverse_validate:
  - current_state: ["(at ball2 room1)", "(carry ball1 left)", "(free right)", "(robot-at robot1 room1)"]
    action: "(pick ball2 room1 left)"
    claimed_state: ["(carry ball1 left)", "(carry ball2 left)", "(free right)", "(robot-at robot1 room1)"]
    resulting_state: ["(carry ball1 left)", "(carry ball2 left)", "(free right)", "(robot-at robot1 room1)"]
    state_correct: false
    inverse_action: "(drop ball2 room1 left)"
    inverted_state: ["(at ball2 room1)", "(carry ball1 left)", "(free left)", "(free right)", "(robot-at robot1 room1)"]
    difference: ["(free left)"]
    feasible: false
    reason: "the left gripper holds ball1 and is not free; pick ball2 with the right gripper."
