"""Protocols, settings, keys and the component registry shared by everything else."""
