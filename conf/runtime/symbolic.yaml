# The symbolic runtime: actions applied by the PDDL simulator. fault_rate > 0 makes grasp-like actions
# (fault_actions; empty = every action) slip with that probability, leaving the state unchanged.
name: symbolic
fault_rate: 0.0
fault_actions: []
