"""The paper's published numbers (Westny et al., ITSC 2021), for side-by-side comparison.

All on the real NGSIM US-101 and I-80 data; see ``shared/REFERENCE.md`` for their sources.
"""

from __future__ import annotations

from laneintent.data.labels import CLASS_NAMES

DISTRIBUTION = {
    "us101": {"LCL": 30281, "LCR": 19034, "LK": 874245},
    "i80": {"LCL": 48284, "LCR": 10938, "LK": 882017},
}
"""Table "Distribution of maneuvers": window counts per class."""

LANE_CHANGE_EVENTS = {
    "us101": {"left": 550, "right": 350},
    "i80": {"left": 880, "right": 200},
}
"""Lane-change events per site in NGSIM's 45 minutes, *derived* (not published): the window
counts of :data:`DISTRIBUTION` at up to ~55 windows per event (REFERENCE.md "Calibration
targets"). Left changes dominate on I-80 (on-ramp traffic moving left)."""

ADOPTED_BY_MEMBERS = {
    1: {"precision": 0.904, "recall": 0.982, "f1": 0.941, "accuracy": 0.819},
    2: {"precision": 0.907, "recall": 0.986, "f1": 0.945, "accuracy": 0.827},
    5: {"precision": 0.912, "recall": 0.991, "f1": 0.949, "accuracy": 0.833},
    10: {"precision": 0.912, "recall": 0.988, "f1": 0.948, "accuracy": 0.833},
    15: {"precision": 0.910, "recall": 0.990, "f1": 0.948, "accuracy": 0.833},
    20: {"precision": 0.911, "recall": 0.991, "f1": 0.949, "accuracy": 0.834},
}
"""Table "Performance by adopted metrics" (both highways), AE-SVM with k base learners."""

BASELINES = {
    "V-CNN": {"precision": 0.849, "recall": 0.993, "f1": 0.915, "accuracy": 0.774,
              "lk_recall": 0.698},
    "SP-LSTM": {"precision": 0.905, "recall": 0.987, "f1": 0.945, "accuracy": 0.815,
                "lk_recall": 0.826},
    "SP-CNN": {"precision": 0.881, "recall": 0.988, "f1": 0.931, "accuracy": 0.785,
               "lk_recall": 0.776},
    "AE-SVM": {"precision": 0.872, "recall": 0.990, "f1": 0.927, "accuracy": 0.804,
               "lk_recall": 0.754},
    "AE-SVM*": {"precision": 0.883, "recall": 0.991, "f1": 0.934, "accuracy": 0.808,
                "lk_recall": 0.777},
}
"""Table "Baseline performance by adopted metrics" (combined highways, undersampled)."""


def _gen(p: tuple[float, float, float], r: tuple[float, float, float], acc: float) -> dict:
    return {"precision": dict(zip(CLASS_NAMES, p, strict=True)),
            "recall": dict(zip(CLASS_NAMES, r, strict=True)), "accuracy": acc}


GENERALIZATION = {
    "us101_to_i80": {
        "AE-SVM": _gen((0.691, 0.780, 0.700), (0.852, 0.343, 0.926), 0.708),
        "AE-SVM5": _gen((0.755, 0.769, 0.719), (0.823, 0.474, 0.933), 0.743),
        "AE-SVM*": _gen((0.762, 0.705, 0.787), (0.790, 0.581, 0.897), 0.756),
        "AE-SVM5*": _gen((0.775, 0.710, 0.798), (0.792, 0.606, 0.900), 0.765),
    },
    "i80_to_us101": {
        "AE-SVM": _gen((0.762, 0.655, 0.853), (0.793, 0.788, 0.659), 0.744),
        "AE-SVM5": _gen((0.798, 0.666, 0.840), (0.797, 0.783, 0.695), 0.758),
        "AE-SVM*": _gen((0.882, 0.579, 0.865), (0.683, 0.883, 0.606), 0.725),
        "AE-SVM5*": _gen((0.897, 0.592, 0.874), (0.707, 0.899, 0.606), 0.738),
    },
}
"""Tables "US-101 model on I80 data" and "I80 model on US-101 data"."""

ENSEMBLE_DETECTION_GAIN_S = 0.5
"""§IV: the 20-member ensemble detects lane changes about 0.5 s earlier than one member."""
