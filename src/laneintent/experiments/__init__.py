"""Experiments: the AE-SVM steps, the baseline protocol, imbalance comparisons, claims, transfer."""
