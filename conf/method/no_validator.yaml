# No validator: one planning pass, executed as planned (paper §IV-A-2, Fig. 1a).
name: no_validator
validator: none
steps: []
plan_mode: stepwise
replan_from: scratch
replan_on_execution: false
demos: default
max_demos: 1
