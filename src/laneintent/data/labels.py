"""Manoeuvre label codes, in the one order used by every array, model and report.

A window's label is the manoeuvre at the end of the 4 s prediction horizon (paper §III-A):
lane change left (``LCL``), lane keeping (``LK``) or lane change right (``LCR``). Classifiers
output probabilities with columns in this order (``predict_proba[:, LCL]`` etc.).
"""

from __future__ import annotations

from typing import Final

LCL: Final = 0
"""Lane change to the left (towards lane 1)."""
LK: Final = 1
"""Lane keeping: the majority class."""
LCR: Final = 2
"""Lane change to the right."""

CLASS_CODES: Final = (LCL, LK, LCR)
"""All codes in column order."""
CLASS_NAMES: Final = ("LCL", "LK", "LCR")
"""Names by code: ``CLASS_NAMES[code]``."""
N_CLASSES: Final = len(CLASS_CODES)
