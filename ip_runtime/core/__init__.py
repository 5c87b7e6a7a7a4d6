"""The foundation every other layer stands on: errors, atomic writes, run locks, progress, paths, config base.

Nothing here imports another part of the project.
"""
