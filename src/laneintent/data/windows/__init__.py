"""Observation windows: labels, TTLC, surrounding vehicles and features (paper §III-A/§III-B).

This is the one window builder of the project. A window is identified by its target vehicle
(TV) and its last history frame ``t``; its features are the TV's and its eight surrounding
vehicles' (SVs') state over the downsampled history up to ``t``, plus seven static one-hot
features. Everything is vectorised over windows: frame-indexed row arithmetic and sorted-key
searches, never a per-window DataFrame filter.

Modules (each documents its part of the rules):

:mod:`~laneintent.data.windows.index`
    :class:`TrajectoryIndex` prepares one recording (a canonical trajectory table,
    :data:`laneintent.data.schema.TRAJECTORY_SCHEMA`) for fast lookups: tracks, lateral position and
    velocity (optionally smoothed), lane deviation, and the SV selection at ``t``.
:mod:`~laneintent.data.windows.features`
    :func:`build_windows` turns arbitrary (vehicle, last frame) requests into feature arrays —
    what ``predict`` and the baselines use; the window and feature definitions, synthetic SVs.
:mod:`~laneintent.data.windows.labels`
    :func:`label_windows`: the paper's LCL/LK/LCR labels and TTLC, and
    :data:`SKIP_REASONS` for dropped lane-change candidates.
:mod:`~laneintent.data.windows.extract`
    :func:`extract_windows` finds the labelled windows of a recording and assigns the split;
    :func:`preprocess_site` builds them chunk by chunk into one file for the ``preprocess``
    stage.
:mod:`~laneintent.data.windows.io`
    Window files (:class:`WindowWriter`, :func:`read_windows`), trajectory files
    (:func:`read_trajectories`) and the modelling view :class:`WindowSet`
    (:func:`load_window_set`, :func:`window_set_from_tables`).

The names below are re-exported for users; library code imports from the submodules.
"""

from laneintent.data.windows.extract import (
    Progress,
    RecordingWindows,
    extract_windows,
    preprocess_site,
)
from laneintent.data.windows.features import (
    FeatureBuffers,
    Windows,
    build_rows,
    build_windows,
    buildable,
)
from laneintent.data.windows.index import TrajectoryIndex
from laneintent.data.windows.io import (
    WindowData,
    WindowSet,
    WindowWriter,
    load_window_set,
    read_trajectories,
    read_windows,
    window_data,
    window_set_from_tables,
)
from laneintent.data.windows.labels import SKIP_REASONS, LabelledRows, label_windows

__all__ = [
    "SKIP_REASONS",
    "FeatureBuffers",
    "LabelledRows",
    "Progress",
    "RecordingWindows",
    "TrajectoryIndex",
    "WindowData",
    "WindowSet",
    "WindowWriter",
    "Windows",
    "build_rows",
    "build_windows",
    "buildable",
    "extract_windows",
    "label_windows",
    "load_window_set",
    "preprocess_site",
    "read_trajectories",
    "read_windows",
    "window_data",
    "window_set_from_tables",
]
