# The cooking domain: domains/cooking/ (domain.pddl, domain.yaml, demos.yaml).
name: cooking
path: null                # a domain folder elsewhere; null = domains/cooking
