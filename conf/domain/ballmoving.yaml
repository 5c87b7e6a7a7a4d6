# The ballmoving domain: domains/ballmoving/ (domain.pddl, domain.yaml, demos.yaml).
name: ballmoving
path: null                # a domain folder elsewhere; null = domains/ballmoving
