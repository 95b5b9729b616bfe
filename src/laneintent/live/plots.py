"""The lead-time histogram of a live run: DVC plot data (CSV) and a PNG."""

from __future__ import annotations

from pathlib import Path

from laneintent.artifacts import atomic_path, write_text


def write_histogram_csv(rows: list[dict], path: Path) -> None:
    """``lead_s,crossings`` per bin (bin start), what ``dvc plots show`` reads."""
    lines = ["lead_s,crossings"] + [f"{row['lead_s']:g},{row['crossings']}" for row in rows]
    write_text("\n".join(lines) + "\n", path)


def write_histogram_png(rows: list[dict], metrics: dict, path: Path) -> None:
    """Bar chart of the announced crossings per lead-time bin, with the median and shares."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    events = metrics["events"]
    width = rows[1]["lead_s"] - rows[0]["lead_s"] if len(rows) > 1 else 0.25
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    ax.bar([r["lead_s"] for r in rows], [r["crossings"] for r in rows], width=width * 0.9,
           align="edge", color="#3b75af")
    median = events["median_lead_s_announced"]
    if median is not None:
        ax.axvline(median, color="black", linestyle="--", linewidth=1,
                   label=f"median {median:.2f} s (announced)")
        ax.legend(loc="upper left", frameon=False)
    shares = ", ".join(f"lead ≥ {k}: {v:.0%} of {events['observed_lead_ge'][k]}"
                       for k, v in events["announced_lead_ge"].items() if v is not None)
    ax.set_title(f"{metrics['site']} {metrics['recording']}, {metrics['simulated_s']:g} s live: "
                 f"{events['lane_changes_announced']} of {events['lane_changes_scored']} "
                 f"changes announced\n{shares} seen that long before crossing", fontsize=9)
    ax.set_xlabel("lead time: crossing − first announcement of the correct side (s)")
    ax.set_ylabel("lane changes")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120, bbox_inches="tight")
    plt.close(fig)
