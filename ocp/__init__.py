"""Optimal control and stability on the discrete step Function."""
