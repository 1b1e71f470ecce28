"""Identification of Goman-Khrabrov aerofoil parameters from data."""
