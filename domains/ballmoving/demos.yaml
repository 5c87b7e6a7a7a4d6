# Few-shot demos for each reasoning step (written for this project). Two balls keep them short.
translate:
  - task: "I have 2 balls within 4 rooms. Initially: Robot is in room1. Ball ball1 is in room1. Ball ball2 is in room2. The robot arm is empty. Your goal is to move the balls to specific rooms: ball1 in room2 and ball2 in room2."
    feedback: ""
    init: ["(arm-empty)", "(at ball1 room1)", "(at ball2 room2)", "(robot-at robot1 room1)"]
    goal: ["(at ball1 room2)", "(at ball2 room2)"]
plan_next:
  - goal: ["(at ball1 room2)", "(at ball2 room2)"]
    current_state: ["(arm-empty)", "(at ball1 room1)", "(at ball2 room2)", "(robot-at robot1 room1)"]
    previous_actions: []
    action: "(pick ball1 room1)"
    next_state: ["(at ball2 room2)", "(carry robot1 ball1)", "(robot-at robot1 room1)"]
replan_next:
  - goal: ["(at ball1 room2)", "(at ball2 room2)"]
    current_state: ["(at ball2 room2)", "(carry robot1 ball1)", "(robot-at robot1 room1)"]
    previous_actions: ["(pick ball1 room1)"]
    feedback: "Step 2 (drop ball1 room2) is wrong: the robot is in room1, not in room2."
    action: "(move robot1 room1 room2)"
    next_state: ["(at ball2 room2)", "(carry robot1 ball1)", "(robot-at robot1 room2)"]
plan_whole:
  - goal: ["(at ball1 room2)", "(at ball2 room2)"]
    current_state: ["(arm-empty)", "(at ball1 room1)", "(at ball2 room2)", "(robot-at robot1 room1)"]
    previous_actions: []
    plan:
      - {action: "(pick ball1 room1)", state: ["(at ball2 room2)", "(carry robot1 ball1)", "(robot-at robot1 room1)"]}
      - {action: "(move robot1 room1 room2)", state: ["(at ball2 room2)", "(carry robot1 ball1)", "(robot-at robot1 room2)"]}
      - {action: "(drop ball1 room2)", state: ["(arm-empty)", "(at ball1 room2)", "(at ball2 room2)", "(robot-at robot1 room2)"]}
verify_state:
  - current_state: ["(arm-empty)", "(at ball1 room1)", "(at ball2 room2)", "(robot-at robot1 room1)"]
    action: "(pick ball1 room1)"
    claimed_state: ["(at ball2 room2)", "(carry robot1 ball1)", "(robot-at robot1 room1)"]
    resulting_state: ["(at ball2 room2)", "(carry robot1 ball1)", "(robot-at robot1 room1)"]
    state_correct: true
invert_action:
  - action: "(pick ball1 room1)"
    resulting_state: ["(at ball2 room2)", "(carry robot1 ball1)", "(robot-at robot1 room1)"]
    inverse_action: "(drop ball1 room1)"
    inverted_state: ["(arm-empty)", "(at ball1 room1)", "(at ball2 room2)", "(robot-at robot1 room1)"]
diff_states:
  - current_state: ["(arm-empty)", "(at ball1 room1)", "(at ball2 room2)", "(robot-at robot1 room1)"]
    inverted_state: ["(arm-empty)", "(at ball1 room1)", "(at ball2 room2)", "(robot-at robot1 room2)"]
    difference: ["(robot-at robot1 room1)", "(robot-at robot1 room2)"]
verdict:
  - current_state: ["(arm-empty)", "(at ball1 room1)", "(at ball2 room2)", "(robot-at robot1 room1)"]
    action: "(pick ball2 room2)"
    state_correct: false
    difference: ["(robot-at robot1 room1)", "(robot-at robot1 room2)"]
    feasible: false
    reason: "robot1 is in room1, not room2; move it to room2 first."
check_goal:
  - goal: ["(at ball1 room2)", "(at ball2 room2)"]
    final_state: ["(arm-empty)", "(at ball1 room2)", "(at ball2 room2)", "(robot-at robot1 room2)"]
    goal_reached: true
    reason: "ok"
standard_validate:
  - current_state: ["(arm-empty)", "(at ball1 room1)", "(at ball2 room2)", "(robot-at robot1 room1)"]
    action: "(pick ball2 room2)"
    resulting_state: ["(at ball1 room1)", "(carry robot1 ball2)", "(robot-at robot1 room2)"]
    feasible: false
    reason: "robot1 is in room1, not in room2."
inverse_validate:
  - current_state: ["(arm-empty)", "(at ball1 room1)", "(at ball2 room2)", "(robot-at robot1 room1)"]
    action: "(pick ball2 room2)"
    claimed_state: ["(at ball1 room1)", "(carry robot1 ball2)", "(robot-at robot1 room2)"]
    resulting_state: ["(at ball1 room1)", "(carry robot1 ball2)", "(robot-at robot1 room2)"]
    state_correct: false
    inverse_action: "(drop ball2 room2)"
    inverted_state: ["(arm-empty)", "(at ball1 room1)", "(at ball2 room2)", "(robot-at robot1 room2)"]
    difference: ["(robot-at robot1 room1)", "(robot-at robot1 room2)"]
    feasible: false
    reason: "robot1 is in room1, not room2; move it to room2 first."
