"""Figures, one module per kind: simulation results, the workspace, linearisation and gains."""
