"""Where the simulated US-101 lane changes happen, against all 27 real excerpts -> move_mix.json.

A study run by hand. The shipped real sample holds 9 of 27 CommonRoad US-101 excerpts and
only 35 of their 86 lane changes, so the sample is thin evidence for the share of weaving at
the ramps. This study counts the simulated changes by move (``"5>6"``: lane 5 to the
auxiliary lane 6) over the stretch of road the real excerpts cover (``local_y`` in
``--span``, the sample's span of ``metrics/details/fidelity.json``), per simulated recording
set (one per data seed), with the same event definition as ``preprocess`` and ``fidelity``
(lane-id runs of at least ``preprocess.min_dwell_s``; ramps are interim lanes), and puts
three shares beside the 27 excerpts' with their Wilson 95 % intervals:

- **auxiliary**: changes into or out of lane 6;
- **merges 6>5**: changes out of the auxiliary lane;
- **left**: changes towards lane 1.

The 27 excerpts' counts are those of the project's real-data notes (Lane_ID runs of >= 5
frames, lanes 1-6): 86 changes, 56 left; 24 touch lane 6, 13 of them 6>5 and 11 5>6.

::

    python studies/move_mix.py --raw scratch/spread/data-0-*/raw --raw scratch/spread/data-1-*/raw
"""

from __future__ import annotations

import math
from pathlib import Path

import pyarrow.parquet as pq
import typer

from laneintent.artifacts import write_json
from laneintent.data.sites import SiteGeometry
from laneintent.experiments.transfer import table_moves

ROOT = Path(__file__).resolve().parents[1]
REAL_27 = {"changes": 86, "auxiliary": 24, "merges_6_5": 13, "left": 56}
AUXILIARY_LANE = 6
app = typer.Typer(add_completion=False, help=__doc__)


def wilson(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval of ``successes / n`` (95 % by default)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    centre = p + z * z / (2 * n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    scale = 1 + z * z / n
    return ((centre - half) / scale, (centre + half) / scale)


def shares(moves: dict[str, int]) -> dict[str, object]:
    """Counts and the three shares of a move table ``{"a>b": n}``."""
    total = sum(moves.values())
    touches = sum(n for move, n in moves.items()
                  if str(AUXILIARY_LANE) in move.split(">"))
    merges = moves.get(f"{AUXILIARY_LANE}>{AUXILIARY_LANE - 1}", 0)
    left = sum(n for move, n in moves.items()
               if int(move.split(">")[1]) < int(move.split(">")[0]))
    return {"changes": total,
            "auxiliary": touches / total if total else None,
            "merges_6_5": merges / total if total else None,
            "left": left / total if total else None,
            "moves": dict(sorted(moves.items()))}


def recording_moves(raw: Path, span: tuple[float, float], min_dwell_frames: int) -> dict:
    """Summed move counts of every US-101 recording under ``raw/us101``."""
    site = raw / "us101"
    recordings = sorted(site.glob("*.parquet"))
    if not (site / "geometry.json").is_file() or not recordings:
        raise typer.BadParameter(f"{site}: no US-101 recordings (*.parquet and geometry.json, "
                                 "as download writes them)", param_hint="--raw")
    geometry = SiteGeometry.from_json(site / "geometry.json")
    counts: dict[str, int] = {}
    for path in recordings:
        table = pq.read_table(path, columns=["vehicle_id", "frame", "lane_id", "local_y"])
        table = table.sort_by([("vehicle_id", "ascending"), ("frame", "ascending")])
        for move, n in table_moves(table, geometry.interim_lanes, min_dwell_frames,
                                   span).items():
            counts[move] = counts.get(move, 0) + n
    return counts


@app.command()
def main(
    raw: list[Path] = typer.Option(..., help="A simulated recording set (download's raw/, "
                                   "one per data seed; repeatable)."),
    span: tuple[float, float] = typer.Option((0.0, 287.1), help="local_y range (m) counted: "
                                             "the real sample's span."),
    min_dwell_frames: int = typer.Option(5, help="preprocess.min_dwell_s in 0.1 s frames."),
    out: Path = typer.Option(ROOT / "studies" / "results" / "move_mix.json"),
) -> None:
    """Count the simulated moves per recording set and compare the shares with the 27."""
    real = {key: REAL_27[key] / REAL_27["changes"] for key in ("auxiliary", "merges_6_5", "left")}
    result = {
        "study": "simulated US-101 lane changes by move over the real excerpts' span, against "
                 "all 27 real excerpts (shares with Wilson 95 % intervals)",
        "span_m": list(span),
        "real_27": {key: {"share": round(real[key], 4),
                          "ci": [round(v, 4) for v in wilson(REAL_27[key],
                                                             REAL_27["changes"])]}
                    for key in real} | {"changes": REAL_27["changes"]},
        "simulated": [],
    }
    for path in raw:
        counted = shares(recording_moves(path, span, min_dwell_frames))
        result["simulated"].append({"raw": path.parent.name, **{
            k: round(v, 4) if isinstance(v, float) else v for k, v in counted.items()}})
        typer.echo(f"{path}: {counted['changes']} changes, auxiliary {counted['auxiliary']:.3f}, "
                   f"6>5 {counted['merges_6_5']:.3f}, left {counted['left']:.3f}", err=True)
    write_json(result, out)


if __name__ == "__main__":
    app()
