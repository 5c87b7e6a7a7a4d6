# The blocksworld domain: domains/blocksworld/ (domain.pddl, domain.yaml, demos.yaml).
name: blocksworld
path: null                # a domain folder elsewhere; null = domains/blocksworld
