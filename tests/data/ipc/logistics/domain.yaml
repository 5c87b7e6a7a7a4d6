# Everything else (objects, inverse map, task text, demos) comes from the PDDL and the problem files.
name: logistics
