"""Sweeps: a grid of runs, packed into population jobs, run locally or on Ray, resumable.

``grid`` names the cells; ``pack`` groups them into jobs; ``jobs`` runs one; ``runner`` drives
the whole sweep and its manifest; ``progress`` watches it; ``reproduce`` is the paper's grid.
"""
