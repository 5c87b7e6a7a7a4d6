"""Classical planning: the built-in optimal A*, Fast Downward as a child process, problem generators, demos."""
