"""Simulated NGSIM-like recordings: SUMO with the sublane model, converted to NGSIM rows.

Per site, one road network (:mod:`laneintent.data.sources.sumo_network`) and three recordings with
rising demand and congestion (mild, moderate, heavy; ``SimConfig.demand_veh_per_h``, and
``SimConfig.bottleneck_speed_m_s`` held by a variable speed sign on the ``exit`` edge just
downstream of the section, whose queue spills back into it), as NGSIM's three 15-minute
periods. Each recording is a SUMO run at 0.1 s steps with the SL2015 sublane
lane-change model (``--lateral-resolution``): lane changes are gradual, with the lateral speed
ramped by a bounded lateral acceleration (an S-shaped lateral profile over seconds), and
``lcSigma`` makes lane-keeping vehicles wander within their lane.

Floating-car data (front-bumper centre positions) of the recorded section become NGSIM rows the
way the NGSIM video extraction produced them:

* ``Local_Y`` = longitudinal front position from the section start, ``Local_X`` = lateral front
  centre position from the left road edge (the frame of :func:`laneintent.data.sites.sim_geometry`).
* Tracking noise (``SimConfig.tracking_noise``) is added to both positions first: per vehicle
  and axis a smooth, stationary Gaussian process (standard deviation ``noise_lateral_m`` /
  ``noise_longitudinal_m``, autocorrelation ``exp(-lag**2 / (2 noise_correlation_s**2))``), the
  slow wander of a video tracker's box, plus optional frame-to-frame jitter
  (``noise_jitter_m``). The smooth part has a finite derivative (standard deviation
  ``std / noise_correlation_s``), so a lateral velocity differentiated from the noisy track
  stays as small as NGSIM's; white jitter would turn 0.1 m into ~1.4 m/s
  (:func:`laneintent.data.noise.tracking_noise`).
* ``Lane_ID`` is read off the vehicle's true front-centre position (before the tracking noise)
  against the geometry's lane borders, among the lanes that exist at that ``Local_Y`` (ramps
  and the auxiliary lane by their longitudinal spans; a position where no lane exists goes to
  the nearest one, see :func:`lane_ids_from_position`), so the lane-change frame is the frame
  where the vehicle centre crosses the border. Noise is measurement error only: a slow tracker
  drift of a vehicle riding near a border would otherwise become a lane change that never
  happened (with the default noise ~17 % of all events). ``noise_moves_lanes`` reads the lane
  off the noisy position instead (lane ids that flicker and drift with the tracker). SUMO's own
  lane attribute is not used.
* ``Preceding``/``Following``, ``Space_Headway`` and ``Time_Headway`` follow from the computed
  lanes at each frame.

The rows are written as an NGSIM ``.txt`` file in feet and read back through the same parser
and normaliser as the real data (:mod:`laneintent.data.sources.ngsim_format`).
"""

from __future__ import annotations

import ctypes
import os
import shutil
import signal
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq

from laneintent.config import SimConfig
from laneintent.data.noise import track_starts, tracking_noise
from laneintent.data.schema import FEET
from laneintent.data.sites import RECORDINGS, SITES, SiteGeometry, sim_geometry
from laneintent.data.sources import Recording
from laneintent.data.sources.sumo_network import (
    VEHICLE_CLASSES,
    Demand,
    RoadLayout,
    build_network,
    lane_centres,
    mainline_lanes,
    vtype_id,
    write_bottleneck,
    write_demand,
)
from laneintent.errors import LaneintentError

STEP_S = 0.1
"""SUMO step and NGSIM frame period (10 Hz)."""


RECORDING_START_MS = {
    "us101": (1118846979700, 1118847879700, 1118848779700),
    "i80": (1113433200000, 1113436800000, 1113437700000),
}
"""Global_Time of frame 1 per recording: the real NGSIM period starts (REFERENCE.md)."""

GLOBAL_ORIGIN_FT = {"us101": (6451000.0, 1873000.0), "i80": (6042000.0, 2133000.0)}
"""Global_X/Y of the section's left-edge start (ft); the simulated road runs along Global_Y."""

NO_HEADWAY_TIME_S = 9999.99
"""NGSIM's Time_Headway for a stopped vehicle with a leader (infinite time headway)."""


def find_sumo_binary(name: str) -> str:
    """Path of the SUMO tool ``name`` (``sumo``, ``netconvert``).

    The binary of the ``eclipse-sumo`` package (``sumo.SUMO_HOME/bin``; importing the package
    sets ``SUMO_HOME`` for the children) comes first: the ``sumo`` script it installs beside
    the interpreter is a Python wrapper that runs the binary as *its* child, which would
    outlive a killed stage (the death signal of :func:`die_with_parent` reaches only the direct
    child). Then the interpreter's ``bin``, then ``PATH``.
    """
    import sys

    try:
        import sumo  # eclipse-sumo

        candidate = Path(sumo.SUMO_HOME) / "bin" / name
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return str(candidate)
    except ImportError:
        pass
    beside = Path(sys.executable).parent / name
    if beside.is_file() and os.access(beside, os.X_OK):
        return str(beside)
    found = shutil.which(name)
    if found:
        return found
    raise LaneintentError(f"SUMO tool '{name}' not found: install eclipse-sumo "
                          "(pip install eclipse-sumo)")


def die_with_parent() -> None:
    """In a SUMO child before ``exec``: ask Linux to SIGKILL it when the stage dies.

    A ``finally`` cannot run when the stage is SIGKILLed, so without this the SUMO runs would
    go on writing into a staging directory nobody will read. A no-op off Linux.
    """
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
    except OSError:
        return
    pr_set_pdeathsig = 1
    libc.prctl(pr_set_pdeathsig, signal.SIGKILL, 0, 0, 0)


def recording_seeds(seed: int, site: str, index: int) -> tuple[int, int]:
    """(SUMO seed, noise seed) of recording ``index`` of ``site``, derived from ``seed``."""
    state = np.random.SeedSequence(entropy=seed, spawn_key=(SITES.index(site), index))
    sumo_seed, noise_seed = state.generate_state(2)
    return int(sumo_seed % 2_147_483_647), int(noise_seed)


def lane_change_attributes(config: SimConfig) -> dict[str, float]:
    """SL2015 attributes shared by all vehicle types (SUMO vType attribute names)."""
    return {
        "lcSigma": config.lc_sigma,
        "lcSpeedGain": config.lc_speed_gain,
        "lcKeepRight": config.lc_keep_right,
        "lcStrategic": config.lc_strategic,
        "lcCooperative": config.lc_cooperative,
        "lcSublane": config.lc_sublane,
        "lcAssertive": config.lc_assertive,
        "lcImpatience": config.lc_impatience,
        "lcLaneDiscipline": config.lc_lane_discipline,
        "lcAccelLat": config.lc_accel_lat_m_s2,
    }


@dataclass
class _Run:
    recording: str
    index: int
    fcd: Path
    log: Path
    cmd: list[str]
    process: subprocess.Popen[bytes] | None = None


def _check_network(net: Path, geometry: SiteGeometry, site: str) -> None:
    """The built lanes must sit on the geometry's lane centres (guards the frame mapping)."""
    n_main = mainline_lanes(site)
    expected = sorted(
        (lane.left + lane.right) / 2 for lane in geometry.lanes[: n_main + 1]
    )
    for edge, lanes in lane_centres(net).items():
        if edge in ("ramp", "off"):
            continue
        centres = sorted(-y0 for y0, y1, _, _ in lanes)
        ok = all(np.isclose(c, expected, atol=0.01).any() for c in centres)
        straight = all(abs(y0 - y1) < 0.01 for y0, y1, _, _ in lanes)
        if not (ok and straight):
            raise LaneintentError(f"netconvert built edge '{edge}' of {site} off the "
                                  f"lane borders of the site geometry: {centres}")


def simulate_site(site: str, config: SimConfig, *, seed: int,
                  workdir: Path) -> Iterator[Recording]:
    """Simulate the three recordings of ``site``; yield them in order (mild → heavy).

    Parameters
    ----------
    site
        ``us101`` or ``i80``.
    config
        Simulation settings (``download.sim``).
    seed
        ``base.seed``; every recording derives its own SUMO and noise seeds from it.
    workdir
        Scratch directory for networks, routes and SUMO output (may be deleted afterwards).

    Yields
    ------
    Recording
        Canonical trajectory table (after the NGSIM text round trip), the normaliser's
        repairs, and ``figures``: ``sim_wall_s`` (SUMO run + conversion + NGSIM round trip),
        ``sumo_wall_s`` (SUMO's own clock), ``vehicles_inserted`` and ``vehicles_waiting``
        (not yet inserted at the end), ``teleports``, ``collisions``.
    """
    geometry = sim_geometry(site)
    for recording, rows, figures in simulate_ngsim_rows(site, config, seed=seed,
                                                        workdir=workdir):
        started = time.perf_counter()
        table, repairs = _through_ngsim_path(rows, site, recording, Path(workdir), geometry)
        figures = {**figures, "sim_wall_s": round(figures["sim_wall_s"]
                                                  + time.perf_counter() - started, 2)}
        yield Recording(site=site, recording=recording, table=table, repairs=repairs,
                        figures=figures)


def simulate_ngsim_rows(site: str, config: SimConfig, *, seed: int,
                        workdir: Path) -> Iterator[tuple[str, pd.DataFrame, dict[str, float]]]:
    """The SUMO runs of :func:`simulate_site`: ``(recording, NGSIM rows in feet, figures)``.

    The recordings' SUMO processes run concurrently (``config.parallel_runs``, at most the
    number of CPUs); each is converted as soon as it is its turn and finished.
    """
    if len(config.demand_veh_per_h) != len(RECORDINGS[site]):
        raise LaneintentError(
            f"params: download.sim.demand_veh_per_h: expected {len(RECORDINGS[site])} values "
            f"(one per recording), got {len(config.demand_veh_per_h)}")
    geometry = sim_geometry(site)
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    layout = RoadLayout(upstream_m=config.upstream_m, downstream_m=config.downstream_m)
    net, routes = build_network(site, geometry, layout, workdir, find_sumo_binary("netconvert"))
    _check_network(net, geometry, site)
    sumo = find_sumo_binary("sumo")
    end_s = config.warmup_s + config.duration_s
    runs = []
    for index, (recording, veh_per_h, bottleneck_speed) in enumerate(
        zip(RECORDINGS[site], config.demand_veh_per_h, config.bottleneck_speed_m_s, strict=True)
    ):
        sumo_seed, _ = recording_seeds(seed, site, index)
        demand = Demand(
            mainline_veh_per_h=veh_per_h,
            ramp_veh_per_h=veh_per_h * (config.us101_ramp_share if site == "us101"
                                        else config.i80_ramp_share),
            exit_share=config.us101_exit_share if site == "us101" else 0.0,
            ramp_spread_share=config.ramp_spread_share,
            main_spread_share=config.main_spread_share,
            class_shares={1: config.motorcycle_share, 3: config.truck_share,
                          2: 1.0 - config.motorcycle_share - config.truck_share},
            lane_change=lane_change_attributes(config),
            max_speed_lat_m_s=config.max_speed_lat_m_s,
            end_s=end_s,
        )
        rou = workdir / f"{recording}.rou.xml"
        write_demand(rou, routes, demand)
        fcd = workdir / f"{recording}.fcd.parquet"
        cmd = [
            sumo, "--net-file", str(net), "--route-files", str(rou),
            "--step-length", f"{STEP_S}", "--lateral-resolution",
            f"{config.lateral_resolution_m}", "--seed", str(sumo_seed),
            "--begin", "0", "--end", f"{end_s}",
            "--fcd-output", str(fcd), "--device.fcd.begin", f"{config.warmup_s}",
            "--fcd-output.geo", "false", "--fcd-output.acceleration", "true",
            "--fcd-output.attributes", "x,y,speed,acceleration,type",
            "--statistic-output", str(workdir / f"{recording}.stats.xml"),
            "--collision.action", "warn", "--no-step-log", "true",
            "--default.action-step-length", f"{config.action_step_s}",
        ]
        bottleneck = workdir / f"{recording}.add.xml"
        if write_bottleneck(bottleneck, site, bottleneck_speed):
            cmd += ["--additional-files", str(bottleneck)]
        runs.append(_Run(recording, index, fcd, workdir / f"{recording}.log", cmd))
    slots = max(1, min(len(runs), config.parallel_runs, os.cpu_count() or 1))
    pending = list(runs)

    def launch() -> None:
        while pending and sum(r.process is not None and r.process.poll() is None
                              for r in runs) < slots:
            run = pending.pop(0)
            with run.log.open("wb") as log:
                run.process = subprocess.Popen(run.cmd, stdout=log, stderr=subprocess.STDOUT,
                                               preexec_fn=die_with_parent)

    try:
        launch()
        for run in runs:
            while run.process is None:
                # Every earlier run has finished here, so this one gets a slot now.
                time.sleep(0.05)
                launch()
            code = run.process.wait()
            launch()
            if code != 0:
                tail = run.log.read_text(errors="replace").strip().splitlines()[-3:]
                raise LaneintentError(f"sumo failed for {site}/{run.recording} (exit {code}): "
                                      + " | ".join(tail))
            started = time.perf_counter()
            _, noise_seed = recording_seeds(seed, site, run.index)
            rows = fcd_to_ngsim(pq.read_table(run.fcd).to_pandas(), geometry, config,
                                warmup_s=config.warmup_s, noise_seed=noise_seed,
                                start_ms=RECORDING_START_MS[site][run.index],
                                origin_ft=GLOBAL_ORIGIN_FT[site])
            stats = _sumo_statistics(workdir / f"{run.recording}.stats.xml")
            figures = {
                "sim_wall_s": round(stats["sumo_wall_s"] + time.perf_counter() - started, 2),
                **stats,
            }
            run.fcd.unlink(missing_ok=True)
            yield run.recording, rows, figures
    finally:
        # A consumer that stops early (or an error) must not leave SUMO processes behind.
        for run in runs:
            if run.process is not None and run.process.poll() is None:
                run.process.kill()
                run.process.wait()


def _sumo_statistics(path: Path) -> dict[str, float]:
    import xml.etree.ElementTree as ET

    root = ET.parse(path).getroot()
    vehicles = root.find("vehicles")
    teleports = root.find("teleports")
    safety = root.find("safety")
    performance = root.find("performance")
    return {
        "sumo_wall_s": float(performance.get("clockDuration", 0.0))
        if performance is not None else 0.0,
        "vehicles_inserted": int(vehicles.get("inserted", 0)) if vehicles is not None else 0,
        "vehicles_waiting": int(vehicles.get("waiting", 0)) if vehicles is not None else 0,
        "teleports": int(teleports.get("total", 0)) if teleports is not None else 0,
        "collisions": int(safety.get("collisions", 0)) if safety is not None else 0,
    }


def _through_ngsim_path(rows: pd.DataFrame, site: str, recording: str, workdir: Path,
                        geometry: SiteGeometry):
    """Write ``rows`` as an NGSIM ``.txt`` (feet) and read it back through the normaliser."""
    from laneintent.data.sources.ngsim_format import normalise, read_ngsim_text, write_ngsim_text

    path = workdir / f"trajectories-{recording}.txt"
    write_ngsim_text(rows, path)
    raw = read_ngsim_text(path)
    table, repairs = normalise(raw, site=site, recording=recording, path=path,
                               valid_lanes=geometry.lane_ids)
    path.unlink(missing_ok=True)
    return table, dict(repairs)


def lane_ids_from_position(local_x: np.ndarray, local_y: np.ndarray,
                           geometry: SiteGeometry) -> np.ndarray:
    """NGSIM lane id of each front-centre position (m); arrays of shape ``(N,)``.

    The lane whose lateral interval ``[left, right)`` holds ``local_x``, among the lanes that
    exist at ``local_y`` (``start <= local_y <= end``); a position in no such lane (beyond the
    road edges, or where a lane is absent, e.g. beside the US-101 on-ramp before the auxiliary
    lane begins) belongs to the nearest existing lane. On a shared border the lane to the right
    wins, so a lane change happens on the frame the centre crosses the border.
    """
    local_x = np.asarray(local_x, dtype=float)
    local_y = np.asarray(local_y, dtype=float)
    lanes = sorted(geometry.lanes, key=lambda lane: (lane.left, lane.start))
    best = np.full(local_x.shape, np.inf)
    out = np.zeros(local_x.shape, dtype=np.int64)
    for lane in lanes:
        present = (local_y >= lane.start) & (local_y <= lane.end)
        distance = np.maximum.reduce([lane.left - local_x, local_x - lane.right,
                                      np.zeros_like(local_x)])
        # ``<=``: lanes further right (later in the order) win ties at a shared border.
        better = present & (distance <= best)
        best = np.where(better, distance, best)
        out = np.where(better, lane.lane_id, out)
    # Positions before the section start or after its end: nearest lane at the clipped y.
    missing = ~np.isfinite(best)
    if missing.any():
        clipped = np.clip(local_y[missing], 0.0, geometry.length)
        out[missing] = lane_ids_from_position(local_x[missing], clipped, geometry)
    return out


def neighbours_in_lane(frame: np.ndarray, lane: np.ndarray, local_y: np.ndarray,
                       vehicle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row index of the vehicle ahead / behind in the same lane at the same frame (-1: none)."""
    order = np.lexsort((vehicle, local_y, lane, frame))
    same = (frame[order][1:] == frame[order][:-1]) & (lane[order][1:] == lane[order][:-1])
    ahead = np.full(len(frame), -1, dtype=np.int64)
    behind = np.full(len(frame), -1, dtype=np.int64)
    ahead[order[:-1][same]] = order[1:][same]
    behind[order[1:][same]] = order[:-1][same]
    return ahead, behind


def fcd_to_ngsim(fcd: pd.DataFrame, geometry: SiteGeometry, config: SimConfig, *,
                 warmup_s: float, noise_seed: int, start_ms: int,
                 origin_ft: tuple[float, float]) -> pd.DataFrame:
    """SUMO floating-car data → NGSIM rows (the 18 original columns, feet, sorted).

    Parameters
    ----------
    fcd
        SUMO FCD as read from Parquet: ``timestep_time``, ``vehicle_id``, ``vehicle_x``,
        ``vehicle_y``, ``vehicle_speed``, ``vehicle_acceleration``, ``vehicle_type``.
    geometry
        The simulated site's geometry; rows outside ``[0, geometry.length]`` are dropped.
    warmup_s
        Simulation time of frame 1.
    noise_seed
        Seed of the tracking noise.
    start_ms
        Global_Time (epoch ms) of frame 1.
    origin_ft
        Global_X/Y (ft) of the section start at the left road edge.
    """
    t = fcd["timestep_time"].to_numpy()
    x = fcd["vehicle_x"].to_numpy()
    keep = (t >= warmup_s - 1e-6) & (x >= 0.0) & (x <= geometry.length)
    fcd = fcd.loc[keep]
    frame = np.rint((fcd["timestep_time"].to_numpy() - warmup_s) / STEP_S).astype(np.int64) + 1
    sumo_id = fcd["vehicle_id"].to_numpy().astype(str)
    # Integer ids in order of first appearance in the recording (ties by SUMO id).
    names, inverse = np.unique(sumo_id, return_inverse=True)
    first_frame = np.full(len(names), np.iinfo(np.int64).max)
    np.minimum.at(first_frame, inverse, frame)
    rank = np.lexsort((np.arange(len(names)), first_frame))
    new_id = np.empty(len(names), dtype=np.int64)
    new_id[rank] = np.arange(1, len(names) + 1)
    vehicle = new_id[inverse]
    order = np.lexsort((frame, vehicle))
    vehicle, frame = vehicle[order], frame[order]
    local_y = fcd["vehicle_x"].to_numpy()[order]
    local_x = -fcd["vehicle_y"].to_numpy()[order]
    speed = fcd["vehicle_speed"].to_numpy()[order].astype(float)
    accel = fcd["vehicle_acceleration"].to_numpy()[order].astype(float)
    vtype = fcd["vehicle_type"].to_numpy().astype(str)[order]

    n = len(vehicle)
    track_start = track_starts(vehicle)
    true_x, true_y = local_x, local_y
    if config.tracking_noise and n:
        rng = np.random.default_rng(noise_seed)
        shape = {"correlation_s": config.noise_correlation_s,
                 "jitter_std": config.noise_jitter_m,
                 "amplitude_spread": config.noise_amplitude_spread}
        local_x = local_x + tracking_noise(track_start, n, config.noise_lateral_m, rng, **shape)
        local_y = local_y + tracking_noise(track_start, n, config.noise_longitudinal_m, rng,
                                           **shape)
    # Positions are rounded as written (1/1000 ft) before anything is derived from them, so
    # that the lane ids equal the border rule applied to the Local_X that is read back.
    local_x_ft = np.round(local_x / FEET, 3)
    local_y_ft = np.round(local_y / FEET, 3)
    local_x = local_x_ft * FEET
    local_y = local_y_ft * FEET
    if config.noise_moves_lanes or not config.tracking_noise:
        lane = lane_ids_from_position(local_x, local_y, geometry)
    else:
        lane = lane_ids_from_position(true_x, true_y, geometry)

    sizes = {vtype_id(code, k): (code, length, width)
             for code, spec in VEHICLE_CLASSES.items()
             for k, (length, width) in enumerate(spec.sizes)}
    try:
        v_class, v_length, v_width = (np.array(col) for col in zip(*(sizes[v] for v in vtype),
                                                                    strict=True))
    except KeyError as exc:  # pragma: no cover - the route file only uses known types
        raise LaneintentError(f"FCD names an unknown vehicle type {exc}") from None
    if n == 0:
        v_class = v_length = v_width = np.zeros(0)

    ahead, behind = neighbours_in_lane(frame, lane, local_y, vehicle)
    has_ahead = ahead >= 0
    space = np.where(has_ahead, local_y[np.maximum(ahead, 0)] - local_y, 0.0)
    # NGSIM writes 9999.99 s for a (nearly) stopped follower; a crawling one must not exceed it.
    time_headway = np.where(
        has_ahead, np.where(speed > 0.01, np.minimum(space / np.maximum(speed, 0.01),
                                                      NO_HEADWAY_TIME_S), NO_HEADWAY_TIME_S),
        0.0)
    total_frames = np.diff(np.append(track_start, n))[np.cumsum(
        np.r_[True, vehicle[1:] != vehicle[:-1]]) - 1] if n else np.zeros(0, dtype=np.int64)
    return pd.DataFrame({
        "Vehicle_ID": vehicle,
        "Frame_ID": frame,
        "Total_Frames": total_frames,
        "Global_Time": start_ms + (frame - 1) * 100,
        "Local_X": local_x_ft,
        "Local_Y": local_y_ft,
        "Global_X": np.round(origin_ft[0] + local_x_ft, 3),
        "Global_Y": np.round(origin_ft[1] + local_y_ft, 3),
        "v_Length": np.round(v_length / FEET, 2),
        "v_Width": np.round(v_width / FEET, 2),
        "v_Class": v_class.astype(np.int64),
        "v_Vel": np.round(speed / FEET, 2),
        "v_Acc": np.round(accel / FEET, 2),
        "Lane_ID": lane,
        "Preceding": np.where(has_ahead, vehicle[np.maximum(ahead, 0)], 0),
        "Following": np.where(behind >= 0, vehicle[np.maximum(behind, 0)], 0),
        "Space_Headway": np.round(space / FEET, 2),
        "Time_Headway": np.round(time_headway, 2),
    })
