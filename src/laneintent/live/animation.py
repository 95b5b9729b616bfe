"""Top view of a live run: vehicles coloured by predicted intention, announcements, crossings.

Each vehicle is drawn at its true position (front bumper, length x width); its fill blends grey
(lane keeping) towards blue by ``p(LCL)`` and towards red by ``p(LCR)``; white means not yet
scored (under 4 s of history). An announced vehicle gets a black outline and an arrowhead
towards its side; a lane-border crossing is marked by a star for 2 s, labelled with its lead
time (or "missed"). The lateral axis is stretched (the section is ~25 m wide, 640 m long).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from laneintent.artifacts import atomic_path
from laneintent.config import LiveConfig, PreprocessConfig
from laneintent.data.labels import LCL, LCR, LK
from laneintent.data.schema import FRAME_PERIOD_S
from laneintent.data.sites import SiteGeometry
from laneintent.live.events import crossing_outcomes, find_crossings
from laneintent.live.loop import LiveRun

_GREY = np.array([0.75, 0.75, 0.75])
_BLUE = np.array([0.12, 0.35, 0.85])
_RED = np.array([0.85, 0.15, 0.12])
_MARK_FRAMES = 20
"""A crossing stays marked this many frames."""


def _colours(proba: np.ndarray) -> np.ndarray:
    """RGB ``(n, 3)`` from (LCL, LK, LCR) probabilities ``(n, 3)``."""
    left, right = proba[:, [LCL]], proba[:, [LCR]]
    return np.clip(_GREY + left * (_BLUE - _GREY) + right * (_RED - _GREY), 0.0, 1.0)


def _crossing_labels(run: LiveRun, geometry: SiteGeometry, preprocess: PreprocessConfig,
                     config: LiveConfig) -> list[tuple[int, int, int, str]]:
    """``(vehicle, frame, side, label)`` per crossing: its lead time, or why there is none."""
    steps = run.steps
    vehicle = np.concatenate([s.vehicle_id for s in steps])
    frame = np.concatenate([np.full(len(s), s.frame) for s in steps])
    lane = np.concatenate([s.lane_id for s in steps])
    order = np.lexsort((frame, vehicle))
    crossings = find_crossings(vehicle[order], frame[order], lane[order],
                               geometry.interim_lanes, preprocess.min_dwell_frames)
    scored = run.scored()
    horizon = int(round(config.horizon_s / FRAME_PERIOD_S))
    outcomes = crossing_outcomes(crossings, scored["vehicle"], scored["frame"],
                                 scored["state"], horizon)
    lead = dict(zip(outcomes.event.tolist(), outcomes.first_flag_s.tolist(), strict=True))
    labels = []
    for e in range(len(crossings)):
        if e not in lead:
            text = "not scored"
        elif lead[e] > 0:
            text = f"lead {lead[e]:.1f} s"
        else:
            text = "missed"
        labels.append((int(crossings.vehicle[e]), int(crossings.frame[e]),
                       int(crossings.side[e]), text))
    return labels


def _road(ax, geometry: SiteGeometry) -> None:
    for lane in geometry.lanes:
        start, end = max(lane.start, 0.0), min(lane.end, geometry.length)
        ax.fill_between([start, end], lane.left, lane.right, color="#f2f2f2", zorder=0,
                        linewidth=0)
        for border in (lane.left, lane.right):
            ax.plot([start, end], [border, border], color="#9a9a9a", linewidth=0.6,
                    linestyle=(0, (6, 6)), zorder=1)


def write_animation(run: LiveRun, geometry: SiteGeometry, preprocess: PreprocessConfig,
                    config: LiveConfig, gif: Path, still: Path | None = None, *,
                    start_s: float = 0.0, seconds: float = 20.0, fps: int = 10) -> Path | None:
    """Write the GIF of frames ``start_s .. start_s + seconds`` (and optionally one still).

    The still is the frame with the most marked crossings, then the most announced vehicles
    (ties: the earliest); returns its path (None without ``still``).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.collections import PolyCollection

    first = int(round(start_s / FRAME_PERIOD_S))
    steps = run.steps[first:first + int(round(seconds / FRAME_PERIOD_S))]
    if not steps:
        raise ValueError(f"no frames from {start_s} s on (the run has "
                         f"{len(run.steps) * FRAME_PERIOD_S:g} s)")
    by_frame: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    for vehicle, frame, proba, state in zip(run.vehicle, run.frame, run.proba, run.state,
                                            strict=True):
        by_frame[int(frame[0])] = (vehicle, proba, state)
    crossings = _crossing_labels(run, geometry, preprocess, config)

    fig, ax = plt.subplots(figsize=(14, 3.4))
    _road(ax, geometry)
    ax.set_xlim(0, geometry.length)
    right_edge = max(lane.right for lane in geometry.lanes)
    ax.set_ylim(right_edge + 1.0, -1.0)  # left road edge on top, as seen driving along +x
    ax.set_xlabel("along the road (m)")
    ax.set_ylabel("lateral (m)")
    bodies = PolyCollection([], edgecolors="none", zorder=3)
    ax.add_collection(bodies)
    # The lateral axis is inverted (left on top): "^" points to the left lane.
    arrows = {LCL: ax.scatter([], [], s=36, marker="^", c="black", zorder=5),
              LCR: ax.scatter([], [], s=36, marker="v", c="black", zorder=5)}
    stars = ax.scatter([], [], s=160, marker="*", c="gold", edgecolors="black", zorder=6)
    title = ax.set_title("", fontsize=10, loc="left")
    texts: list = []

    def draw(step_index: int) -> None:
        rows = steps[step_index]
        vehicle, proba, state = by_frame.get(rows.frame, (np.zeros(0, np.int64),
                                                          np.zeros((0, 3)), np.zeros(0)))
        colour = np.ones((len(rows), 3))
        position = np.searchsorted(vehicle, rows.vehicle_id)
        hit = (position < len(vehicle)) & (vehicle[np.minimum(position, len(vehicle) - 1)]
                                           == rows.vehicle_id) if len(vehicle) else \
            np.zeros(len(rows), dtype=bool)
        colour[hit] = _colours(proba[position[hit]])
        side = np.full(len(rows), LK, dtype=np.int64)
        side[hit] = state[position[hit]]
        front, centre = rows.true_y, rows.true_x
        length, width = rows.length.astype(float), rows.width.astype(float)
        boxes = np.stack([
            np.stack([front - length, centre - width / 2], axis=1),
            np.stack([front, centre - width / 2], axis=1),
            np.stack([front, centre + width / 2], axis=1),
            np.stack([front - length, centre + width / 2], axis=1)], axis=1)
        bodies.set_verts(list(boxes))
        bodies.set_facecolors(colour)
        announced = (side == LCL) | (side == LCR)
        edge = np.where(announced[:, None], [[0, 0, 0, 1]], [[0.4, 0.4, 0.4, 1]])
        bodies.set_edgecolors(edge)
        bodies.set_linewidths(np.where(announced, 1.6, 0.4))
        for code, marker in arrows.items():
            mine = side == code
            offset = (-1.0 if code == LCL else 1.0) * (width[mine] / 2 + 0.9)
            marker.set_offsets(np.column_stack([front[mine] - length[mine] / 2,
                                                centre[mine] + offset])
                               if mine.any() else np.zeros((0, 2)))
        for text in texts:
            text.remove()
        texts.clear()
        marks = []
        lookup = dict(zip(rows.vehicle_id.tolist(), zip(front.tolist(), centre.tolist(),
                                                       strict=True), strict=True))
        for crossing_vehicle, crossing_frame, _, label in crossings:
            if 0 <= rows.frame - crossing_frame < _MARK_FRAMES and crossing_vehicle in lookup:
                x, y = lookup[crossing_vehicle]
                marks.append((x, y))
                texts.append(ax.text(x, y - 1.6, label, fontsize=8, ha="center",
                                     va="bottom", zorder=7,
                                     bbox={"boxstyle": "round,pad=0.2", "fc": "white",
                                           "ec": "none", "alpha": 0.8}))
        stars.set_offsets(np.array(marks) if marks else np.zeros((0, 2)))
        t = (rows.frame - 1) * FRAME_PERIOD_S
        title.set_text(f"{run.site} {run.recording}  t = {t:5.1f} s   {len(rows)} vehicles, "
                       f"{int(hit.sum())} scored, {int(announced.sum())} announced   "
                       "(blue: p(left), red: p(right), grey: keep; ▲▼ announced; ★ crossing)")

    # Pillow picks the format from the suffix: the partial file must end in .gif too.
    gif.parent.mkdir(parents=True, exist_ok=True)
    partial = gif.with_name(f".{gif.stem}.partial{gif.suffix}")
    try:
        animation = FuncAnimation(fig, draw, frames=len(steps), interval=1000 / fps)
        animation.save(str(partial), writer=PillowWriter(fps=fps), dpi=80)
        os.replace(partial, gif)
    finally:
        partial.unlink(missing_ok=True)
    if still is not None:
        # The frame showing the most crossings (with their lead), then the most announcements.
        marked = [sum(0 <= s.frame - frame < _MARK_FRAMES for _, frame, _, _ in crossings)
                  for s in steps]
        announced = [int(np.isin(by_frame.get(s.frame, (np.zeros(0),) * 3)[2],
                                 (LCL, LCR)).sum()) for s in steps]
        draw(max(range(len(steps)), key=lambda i: (marked[i], announced[i], -i)))
        with atomic_path(still) as tmp:
            fig.savefig(tmp, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return still
