"""`ip-run`'s task type: the episode, its settings (`RunConfig`) and the run directory it writes."""
