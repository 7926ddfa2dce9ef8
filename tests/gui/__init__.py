"""Helpers for the GUI tests: each GL scenario runs in its own interpreter (GL contexts
and libglfw platforms do not mix within one process)."""
