# Only the name: objects, inverse map, task text and demos come from the PDDL and the problem files.
name: labyrinth
