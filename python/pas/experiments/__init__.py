"""Experiments over many runs: ``pas.experiments.sweep`` (``python -m pas.sweep``, Ray)."""
