# Few-shot demos for each reasoning step (written for this project). Two pots keep them short.
translate:
  - task: "I have 2 pots and 6 different ingredients. Each ingredient can only be picked up once. Initially: The robot arm is empty and all pots are empty. Your goal is to add ingredients to pots by following the recipes: pot1 contains ingredient1, ingredient2. pot2 contains ingredient1. Each pot must contain exactly the listed ingredients and nothing else."
    feedback: ""
    init: ["(arm-empty)"]
    goal: ["(contain pot1 ingredient1)", "(contain pot1 ingredient2)", "(contain pot2 ingredient1)",
           "(not (contain pot1 ingredient3))", "(not (contain pot1 ingredient4))", "(not (contain pot1 ingredient5))",
           "(not (contain pot1 ingredient6))", "(not (contain pot2 ingredient2))", "(not (contain pot2 ingredient3))",
           "(not (contain pot2 ingredient4))", "(not (contain pot2 ingredient5))", "(not (contain pot2 ingredient6))"]
plan_next:
  - goal: ["(contain pot1 ingredient1)", "(contain pot1 ingredient2)", "(contain pot2 ingredient1)"]
    current_state: ["(arm-empty)"]
    previous_actions: []
    action: "(pick ingredient1)"
    next_state: ["(holding ingredient1)", "(picked ingredient1)"]
replan_next:
  - goal: ["(contain pot1 ingredient1)", "(contain pot1 ingredient2)", "(contain pot2 ingredient1)"]
    current_state: ["(contain pot1 ingredient1)", "(holding ingredient1)", "(picked ingredient1)"]
    previous_actions: ["(pick ingredient1)", "(add ingredient1 pot1)"]
    feedback: "Step 3 (pick ingredient2) is wrong: the arm is already holding ingredient1."
    action: "(add ingredient1 pot2)"
    next_state: ["(contain pot1 ingredient1)", "(contain pot2 ingredient1)", "(holding ingredient1)", "(picked ingredient1)"]
plan_whole:
  - goal: ["(contain pot1 ingredient1)", "(contain pot1 ingredient2)", "(contain pot2 ingredient1)"]
    current_state: ["(arm-empty)"]
    previous_actions: []
    plan:
      - {action: "(pick ingredient1)", state: ["(holding ingredient1)", "(picked ingredient1)"]}
      - {action: "(add ingredient1 pot1)", state: ["(contain pot1 ingredient1)", "(holding ingredient1)", "(picked ingredient1)"]}
      - {action: "(add ingredient1 pot2)", state: ["(contain pot1 ingredient1)", "(contain pot2 ingredient1)", "(holding ingredient1)", "(picked ingredient1)"]}
      - {action: "(putdown ingredient1)", state: ["(arm-empty)", "(contain pot1 ingredient1)", "(contain pot2 ingredient1)", "(picked ingredient1)"]}
      - {action: "(pick ingredient2)", state: ["(contain pot1 ingredient1)", "(contain pot2 ingredient1)", "(holding ingredient2)", "(picked ingredient1)", "(picked ingredient2)"]}
      - {action: "(add ingredient2 pot1)", state: ["(contain pot1 ingredient1)", "(contain pot1 ingredient2)", "(contain pot2 ingredient1)", "(holding ingredient2)", "(picked ingredient1)", "(picked ingredient2)"]}
verify_state:
  - current_state: ["(arm-empty)"]
    action: "(pick ingredient1)"
    claimed_state: ["(holding ingredient1)", "(picked ingredient1)"]
    resulting_state: ["(holding ingredient1)", "(picked ingredient1)"]
    state_correct: true
invert_action:
  - action: "(pick ingredient1)"
    resulting_state: ["(holding ingredient1)", "(picked ingredient1)"]
    inverse_action: "(unpick ingredient1)"
    inverted_state: ["(arm-empty)"]
diff_states:
  - current_state: ["(holding ingredient1)", "(picked ingredient1)"]
    inverted_state: ["(arm-empty)", "(picked ingredient1)"]
    difference: ["(arm-empty)", "(holding ingredient1)"]
verdict:
  - current_state: ["(holding ingredient1)", "(picked ingredient1)"]
    action: "(pick ingredient2)"
    state_correct: false
    difference: ["(arm-empty)", "(holding ingredient1)"]
    feasible: false
    reason: "the arm is holding ingredient1, not empty; add it or put it down first."
check_goal:
  - goal: ["(contain pot1 ingredient1)", "(contain pot2 ingredient1)", "(not (contain pot2 ingredient2))"]
    final_state: ["(arm-empty)", "(contain pot1 ingredient1)", "(contain pot2 ingredient1)", "(picked ingredient1)"]
    goal_reached: true
    reason: "ok"
standard_validate:
  - current_state: ["(holding ingredient1)", "(picked ingredient1)"]
    action: "(pick ingredient2)"
    resulting_state: ["(holding ingredient2)", "(picked ingredient1)", "(picked ingredient2)"]
    feasible: false
    reason: "the arm is already holding ingredient1."
inverse_validate:
  - current_state: ["(holding ingredient1)", "(picked ingredient1)"]
    action: "(pick ingredient2)"
    claimed_state: ["(holding ingredient2)", "(picked ingredient1)", "(picked ingredient2)"]
    resulting_state: ["(holding ingredient2)", "(picked ingredient1)", "(picked ingredient2)"]
    state_correct: false
    inverse_action: "(unpick ingredient2)"
    inverted_state: ["(arm-empty)", "(picked ingredient1)"]
    difference: ["(arm-empty)", "(holding ingredient1)"]
    feasible: false
    reason: "the arm is holding ingredient1, not empty; add it or put it down first."
