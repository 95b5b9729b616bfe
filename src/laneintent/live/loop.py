"""The closed loop: every 0.1 s, every vehicle in the section scored and announced.

Per step: SUMO advances 0.1 s; the section's vehicles become canonical rows
(:class:`~laneintent.live.tracking.LiveTracks`: ids, causal tracking noise, lane ids); the rows
go into the ring buffer (:class:`~laneintent.live.buffer.HistoryBuffer`); the windows of every
vehicle with a full history are built by the ``preprocess`` code and scored in one batch
(:meth:`laneintent.predictor.Predictor.predict_windows`); the announcer updates
(:class:`~laneintent.live.announcer.Announcer`). Each stage of a step is timed with
``time.perf_counter``; the whole step (``loop``) includes SUMO's own step.

:func:`run_scene` runs a SUMO scene of ``download.source = sim``; :func:`run_steps` is the
loop over any source of per-frame rows (a scene, or a recorded trajectory replayed).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa

from laneintent.config import LiveConfig, SimConfig
from laneintent.data.schema import (
    FEET,
    FRAME_PERIOD_S,
    N_FEATURES,
    N_STATIC_FEATURES,
    TRAJECTORY_SCHEMA,
    validate_trajectories,
)
from laneintent.data.sites import RECORDINGS, SiteGeometry, sim_geometry
from laneintent.data.sources.sim import RECORDING_START_MS, scene_command
from laneintent.data.sources.sim_fcd import NO_HEADWAY_TIME_S, neighbours_in_lane
from laneintent.evaluation.events import EventOutcomes
from laneintent.evaluation.operating import announce_stream
from laneintent.live.announcer import Announcer
from laneintent.live.buffer import HistoryBuffer
from laneintent.live.events import (
    Crossings,
    crossing_outcomes,
    false_alarm_interval,
    find_crossings,
    find_episodes,
    lead_histogram,
    lead_time_summary,
    match_episodes,
)
from laneintent.live.scene import SumoScene
from laneintent.live.tracking import LiveTracks, StepRows, rows_from_table
from laneintent.predictor import Predictor
from laneintent.progress import Progress

TIMING_STAGES = ("loop", "sumo", "windows", "predict")
"""Per-step wall-clock timings: the whole step; SUMO's step with reading the vehicles and
converting them to rows; buffer update and window building; the batched prediction alone."""

CPU_TIMINGS = ("loop_cpu", "predict_cpu")
"""The same as CPU time of the loop's thread (``time.thread_time``): what the step costs
without the time the thread waited for a core (on a shared machine, the p99 of the wall clock
is mostly that wait)."""


@dataclass
class LiveRun:
    """What a live run recorded.

    ``steps``: the rows of every frame (:class:`StepRows`). Scored windows, one entry per
    (vehicle, frame), arrays ``(M,)`` / ``(M, 3)``: ``vehicle``, ``frame``, ``proba``,
    ``state`` (announcer state), ``announced``; with ``keep_windows`` also the windows
    themselves (``features`` ``(M, T, 36)``, ``static`` ``(M, 7)``, ``sv_ids`` ``(M, 8)``).
    ``timings``: seconds per step for each of :data:`TIMING_STAGES`, and the counts
    ``vehicles`` / ``windows_per_step`` per step.
    """

    site: str
    recording: str
    start_ms: int
    lane_ids: tuple[int, ...]
    steps: list[StepRows] = field(default_factory=list)
    vehicle: list[np.ndarray] = field(default_factory=list)
    frame: list[np.ndarray] = field(default_factory=list)
    proba: list[np.ndarray] = field(default_factory=list)
    state: list[np.ndarray] = field(default_factory=list)
    announced: list[np.ndarray] = field(default_factory=list)
    features: list[np.ndarray] = field(default_factory=list)
    static: list[np.ndarray] = field(default_factory=list)
    sv_ids: list[np.ndarray] = field(default_factory=list)
    timings: dict[str, list[float]] = field(
        default_factory=lambda: {name: [] for name in (*TIMING_STAGES, *CPU_TIMINGS,
                                                       "vehicles", "windows_per_step")})

    def scored(self) -> dict[str, np.ndarray]:
        """The scored windows as arrays (see the class docstring)."""
        if not self.vehicle:
            return {"vehicle": np.zeros(0, np.int64), "frame": np.zeros(0, np.int64),
                    "proba": np.zeros((0, 3)), "state": np.zeros(0, np.int8),
                    "announced": np.zeros(0, bool)}
        return {"vehicle": np.concatenate(self.vehicle), "frame": np.concatenate(self.frame),
                "proba": np.concatenate(self.proba), "state": np.concatenate(self.state),
                "announced": np.concatenate(self.announced)}

    def windows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(features, static, sv_ids)`` of the scored windows (runs with ``keep_windows``)."""
        if not self.features:
            raise ValueError("the run kept no windows (keep_windows=False, or none scored)")
        return (np.concatenate(self.features), np.concatenate(self.static),
                np.concatenate(self.sv_ids))

    def trajectory(self) -> pa.Table:
        """The recorded trajectory as a canonical table (what ``download`` would have written
        for these rows; validated, sorted by (vehicle, frame))."""
        return recorded_table(self.steps, self.site, self.recording, self.start_ms,
                              self.lane_ids)


def recorded_table(steps: list[StepRows], site: str, recording: str, start_ms: int,
                   lane_ids: tuple[int, ...] | None = None) -> pa.Table:
    """Canonical trajectory table (:data:`TRAJECTORY_SCHEMA`) of per-frame rows; lane ids
    checked against ``lane_ids`` (default: those of the simulated ``site``)."""
    def cat(name: str) -> np.ndarray:
        return np.concatenate([getattr(s, name) for s in steps])

    frame = np.concatenate([np.full(len(s), s.frame, dtype=np.int64) for s in steps])
    vehicle = cat("vehicle_id")
    order = np.lexsort((frame, vehicle))
    frame, vehicle = frame[order], vehicle[order]
    columns = {name: cat(name)[order] for name in (
        "local_x", "local_y", "speed", "acceleration", "length", "width", "v_class", "lane_id")}
    lane, local_y, speed = columns["lane_id"], columns["local_y"], columns["speed"]
    ahead, behind = neighbours_in_lane(frame, lane, local_y, vehicle)
    has_ahead = ahead >= 0
    space_ft = np.round(np.where(has_ahead, local_y[np.maximum(ahead, 0)] - local_y, 0.0)
                        / FEET, 2)
    space = space_ft * FEET
    speed64 = speed.astype(float)
    time_headway = np.where(
        has_ahead, np.where(speed64 > 0.01, np.minimum(space / np.maximum(speed64, 0.01),
                                                        NO_HEADWAY_TIME_S), NO_HEADWAY_TIME_S),
        0.0)
    arrays = {
        "site": [site] * len(frame), "recording": [recording] * len(frame),
        "vehicle_id": vehicle, "frame": frame, "global_time": start_ms + (frame - 1) * 100,
        **columns,
        "preceding": np.where(has_ahead, vehicle[np.maximum(ahead, 0)], 0),
        "following": np.where(behind >= 0, vehicle[np.maximum(behind, 0)], 0),
        "space_headway": space, "time_headway": np.round(time_headway, 2),
    }
    table = pa.Table.from_pydict({f.name: pa.array(arrays[f.name]).cast(f.type)
                                  for f in TRAJECTORY_SCHEMA}, schema=TRAJECTORY_SCHEMA)
    return validate_trajectories(table, f"live/{site}/{recording}",
                                 list(lane_ids or sim_geometry(site).lane_ids))


def _warm_up(predictor: Predictor) -> None:
    """One prediction before timing: the first call allocates and initialises."""
    config = predictor.preprocess
    predictor.predict_windows(np.zeros((8, config.steps, N_FEATURES), np.float32),
                              np.zeros((8, N_STATIC_FEATURES), np.float32))


def run_steps(source: Iterator[tuple[StepRows, float]], predictor: Predictor,
              geometry: SiteGeometry, config: LiveConfig, *, site: str, recording: str,
              start_ms: int = 0, keep_windows: bool = False) -> LiveRun:
    """The loop over ``source``: per frame its rows and the seconds it took to produce them.

    Runs with ``config.threads`` torch / BLAS threads; ``keep_windows`` records every built
    window (tests).
    """
    import torch
    from threadpoolctl import threadpool_limits

    run = LiveRun(site=site, recording=recording, start_ms=start_ms,
                  lane_ids=tuple(geometry.lane_ids))
    buffer = HistoryBuffer(geometry, predictor.preprocess, site, recording)
    announcer = Announcer(config.threshold, config.consecutive_steps)
    threads = torch.get_num_threads()
    torch.set_num_threads(config.threads)
    try:
        with threadpool_limits(config.threads):
            _warm_up(predictor)
            steps = iter(source)
            while True:
                source_cpu = time.thread_time()
                try:
                    rows, source_s = next(steps)
                except StopIteration:
                    break
                started = time.perf_counter()
                run.steps.append(rows)
                buffer.push(rows)
                built = buffer.windows() if len(rows) else None
                windows_done = time.perf_counter()
                predict_cpu = 0.0
                n_windows = 0
                if built is not None and len(built):
                    windows_cpu = time.thread_time()
                    proba = predictor.predict_windows(built.windows.features,
                                                      built.windows.static)
                    predicted = time.perf_counter()
                    predict_cpu = time.thread_time() - windows_cpu
                    state, announced = announcer.update(rows.frame, built.vehicle_id, proba)
                    run.vehicle.append(built.vehicle_id)
                    run.frame.append(np.full(len(built), rows.frame, dtype=np.int64))
                    run.proba.append(proba)
                    run.state.append(state)
                    run.announced.append(announced)
                    n_windows = len(built)
                    if keep_windows:
                        run.features.append(built.windows.features.copy())
                        run.static.append(built.windows.static.copy())
                        run.sv_ids.append(built.windows.sv_ids.copy())
                else:
                    predicted = windows_done
                finished = time.perf_counter()
                timing = run.timings
                timing["sumo"].append(source_s)
                timing["windows"].append(windows_done - started)
                timing["predict"].append(predicted - windows_done)
                timing["loop"].append(source_s + finished - started)
                timing["loop_cpu"].append(time.thread_time() - source_cpu)
                timing["predict_cpu"].append(predict_cpu)
                timing["vehicles"].append(len(rows))
                timing["windows_per_step"].append(n_windows)
    finally:
        torch.set_num_threads(threads)
    return run


def scene_steps(scene: SumoScene, tracks: LiveTracks, warmup_s: float,
                duration_s: float) -> Iterator[tuple[StepRows, float]]:
    """Simulate the warm-up (no rows) now; return the source of the rows of frames
    ``1 .. duration_s / 0.1`` (frame 1 at ``warmup_s``) with the seconds of each SUMO step plus
    conversion."""
    # SUMO's FCD output labels a state with the time its step began: the download's frame 1
    # (FCD time ``warmup_s``) is the state TraCI reports after the step to ``warmup_s + 0.1``.
    for _ in range(int(round(warmup_s / FRAME_PERIOD_S))):
        scene.step()

    def frames() -> Iterator[tuple[StepRows, float]]:
        for frame in range(1, int(round(duration_s / FRAME_PERIOD_S)) + 1):
            started = time.perf_counter()
            scene.step()
            rows = tracks.observe(frame, scene.vehicles())
            yield rows, time.perf_counter() - started

    return frames()


def run_scene(predictor: Predictor, sim: SimConfig, config: LiveConfig, *, seed: int,
              workdir: Path, keep_windows: bool = False, progress: bool = False) -> LiveRun:
    """A live run on recording ``config.recording`` of ``config.site`` as ``download``
    simulates it, for ``config.duration_s`` after the warm-up (files under ``workdir``).

    The scene is the download's run itself (same files, seeds and SUMO options), stopped after
    ``config.duration_s``; a longer run extends the recording's demand to that length.
    ``progress``: report the steps on stderr (:class:`laneintent.progress.Progress`).
    """
    if config.duration_s > sim.duration_s:
        sim = dataclasses.replace(sim, duration_s=config.duration_s)
    index = config.recording_index
    command, noise_seed = scene_command(config.site, sim, seed=seed, index=index,
                                        workdir=workdir)
    geometry = sim_geometry(config.site)
    tracks = LiveTracks(geometry, sim, noise_seed)
    with SumoScene(command) as scene:
        steps = scene_steps(scene, tracks, sim.warmup_s, config.duration_s)
        frames = int(round(config.duration_s / FRAME_PERIOD_S))
        bar = Progress(f"live {config.site}", total=frames, unit="steps", disable=not progress)
        return run_steps(bar.iterate(steps), predictor, geometry, config, site=config.site,
                         recording=RECORDINGS[config.site][index],
                         start_ms=RECORDING_START_MS[config.site][index],
                         keep_windows=keep_windows)


def replay_steps(table: pa.Table) -> Iterator[tuple[StepRows, float]]:
    """A recorded trajectory table's frames as a loop source (no simulation: 0 s per step)."""
    for rows in rows_from_table(table):
        yield rows, 0.0


def run_replay(predictor: Predictor, table: pa.Table, geometry: SiteGeometry,
               config: LiveConfig, *, keep_windows: bool = False,
               progress: bool = False) -> LiveRun:
    """The loop over a recorded trajectory (one recording, e.g. ``data/raw/<site>/...``):
    the same windows, predictions and announcements as if it were happening now
    (``progress``: the steps reported on stderr)."""
    site = str(table.column("site")[0])
    recording = str(table.column("recording")[0])
    # Global_Time of frame 1, so that a recorded table of the run keeps the original times.
    start_ms = (int(table.column("global_time")[0].as_py())
                - (int(table.column("frame")[0].as_py()) - 1) * 100)
    frame = table.column("frame").to_numpy()
    steps = int(frame.max() - frame.min() + 1) if len(frame) else 0
    bar = Progress(f"live {site} replay", total=steps, unit="steps", disable=not progress)
    return run_steps(bar.iterate(replay_steps(table)), predictor, geometry, config, site=site,
                     recording=recording, start_ms=start_ms, keep_windows=keep_windows)


def _percentiles(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"p50_ms": None, "p99_ms": None, "max_ms": None}
    ms = np.asarray(values) * 1e3
    p50, p99 = np.percentile(ms, [50, 99])
    return {"p50_ms": round(float(p50), 3), "p99_ms": round(float(p99), 3),
            "max_ms": round(float(ms.max()), 3)}


def _events(vehicle: np.ndarray, frame: np.ndarray, state: np.ndarray, crossings: Crossings,
            last_tracked: np.ndarray, horizon: int, config: LiveConfig, seed: int,
            resamples: int) -> tuple[dict[str, object], EventOutcomes]:
    """The event figures of announcer states ``state`` of the scored windows (``vehicle``,
    ``frame``), with the vehicle-bootstrap interval of false alarms per vehicle-hour."""
    outcomes = crossing_outcomes(crossings, vehicle, frame, state, horizon)
    episodes = find_episodes(vehicle, frame, state)
    matches = match_episodes(episodes, crossings, last_tracked, horizon)
    vehicle_hours = len(vehicle) * FRAME_PERIOD_S / 3600.0
    events = lead_time_summary(outcomes, len(crossings), matches, vehicle_hours,
                               config.lead_thresholds_s, bootstrap_resamples=resamples,
                               bootstrap_level=config.bootstrap_level, seed=seed)
    ids = np.unique(vehicle)
    coded = dataclasses.replace(episodes, vehicle=np.searchsorted(ids, episodes.vehicle))
    if resamples > 0:
        events["bootstrap"]["false_alarms_per_vehicle_hour"] = false_alarm_interval(  # type: ignore
            coded, matches, np.searchsorted(ids, vehicle), bootstrap_resamples=resamples,
            bootstrap_level=config.bootstrap_level, seed=seed)
    return events, outcomes


def live_metrics(run: LiveRun, geometry: SiteGeometry, predictor: Predictor,
                 config: LiveConfig, seed: int, *, decision: str = "fixed",
                 fixed: tuple[float, int] | None = None,
                 curve: tuple[Sequence[float], Sequence[int]] | None = None,
                 ) -> tuple[dict[str, object], list[dict]]:
    """``metrics/live.json`` and the lead-time histogram rows of a run.

    ``decision`` names where the run's point (``config.threshold`` /
    ``config.consecutive_steps``) came from. ``fixed``: a point ``(threshold,
    consecutive_steps)`` replayed over the run's recorded probabilities and reported under
    ``fixed`` (the announcer is deterministic, so this is what a run at that point announces);
    ``curve``: ``(thresholds, consecutive_steps)`` replayed the same way, every pair, under
    ``curve`` (without intervals).
    """
    scored = run.scored()
    steps = run.steps
    vehicle = np.concatenate([s.vehicle_id for s in steps]) if steps else np.zeros(0, np.int64)
    frame = np.concatenate([np.full(len(s), s.frame) for s in steps]) if steps else vehicle
    lane = np.concatenate([s.lane_id for s in steps]) if steps else vehicle
    order = np.lexsort((frame, vehicle))
    vehicle, frame, lane = vehicle[order], frame[order], lane[order]
    preprocess = predictor.preprocess
    horizon = int(round(config.horizon_s / FRAME_PERIOD_S))
    crossings = find_crossings(vehicle, frame, lane, geometry.interim_lanes,
                               preprocess.min_dwell_frames)
    last_tracked = np.zeros(int(vehicle.max(initial=0)) + 1, dtype=np.int64)
    np.maximum.at(last_tracked, vehicle, frame)

    def measured(state: np.ndarray, resamples: int) -> tuple[dict[str, object], EventOutcomes]:
        return _events(scored["vehicle"], scored["frame"], state, crossings, last_tracked,
                       horizon, config, seed, resamples)

    events, outcomes = measured(scored["state"], config.bootstrap_resamples)
    replayed: dict[str, object] = {}
    if fixed is not None:
        # The same recorded probabilities, announced at the fixed point (Announcer's rule).
        fixed_events, _ = measured(announce_stream(scored["vehicle"], scored["frame"],
                                                   scored["proba"], *fixed),
                                   config.bootstrap_resamples)
        replayed["fixed"] = {"threshold": float(fixed[0]), "consecutive_steps": int(fixed[1]),
                             "events": fixed_events}
    if curve is not None:
        thresholds, grid_steps = curve
        replayed["curve"] = [
            {"threshold": float(t), "consecutive_steps": int(k),
             **{key: value for key, value in measured(
                 announce_stream(scored["vehicle"], scored["frame"], scored["proba"], t, k),
                 0)[0].items() if key != "bootstrap"}}
            for k in grid_steps for t in thresholds]
    timings = run.timings
    per_step = {
        "vehicles_per_step": {"mean": round(float(np.mean(timings["vehicles"])), 2)
                              if timings["vehicles"] else None,
                              "max": int(max(timings["vehicles"], default=0))},
        "windows_per_step": {"mean": round(float(np.mean(timings["windows_per_step"])), 2)
                             if timings["windows_per_step"] else None,
                             "max": int(max(timings["windows_per_step"], default=0))},
    }
    latency: dict[str, object] = {name: _percentiles(timings[name]) for name in TIMING_STAGES}
    latency["cpu"] = {name.removesuffix("_cpu"): _percentiles(timings[name])
                      for name in CPU_TIMINGS}
    latency["threads"] = config.threads
    result = {
        "site": run.site,
        "recording": run.recording,
        "simulated_s": round(len(steps) * FRAME_PERIOD_S, 1),
        "steps": len(steps),
        "vehicles_seen": int(len(np.unique(vehicle))),
        "windows_scored": len(scored["vehicle"]),
        **per_step,
        "latency": latency,
        "threshold": config.threshold,
        "consecutive_steps": config.consecutive_steps,
        "decision": {"source": decision, "threshold": config.threshold,
                     "consecutive_steps": config.consecutive_steps},
        "events": events,
        **replayed,
    }
    return result, lead_histogram(outcomes, config.histogram_bin_s, config.horizon_s)
