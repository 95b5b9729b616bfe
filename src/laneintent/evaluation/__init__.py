"""Evaluation: metrics, the evaluate summary, lane-change events, fidelity, plots and the report."""
