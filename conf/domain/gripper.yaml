# The gripper domain: domains/gripper/ (domain.pddl, domain.yaml, demos.yaml).
name: gripper
path: null                # a domain folder elsewhere; null = domains/gripper
