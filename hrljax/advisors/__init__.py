"""Simulated human advisors: parametrised families whose kind is a grid axis."""
