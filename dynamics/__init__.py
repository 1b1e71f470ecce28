"""Dynamics: aerofoil model, multibody, variational integrator, strip theory, aircraft."""
