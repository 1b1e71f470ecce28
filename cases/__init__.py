"""Concrete studies, shipped data and the gkflight command."""
