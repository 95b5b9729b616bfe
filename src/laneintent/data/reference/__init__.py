"""The project's real reference sample: NGSIM US-101 rows shipped with the package.

``us101-excerpt.txt.gz`` (provenance in ``README.md`` beside this file) holds real NGSIM
US-101 trajectories in the original 18-column text format. It is read by the same parser and
normaliser as every NGSIM file (:mod:`laneintent.data.sources.ngsim.format`), on the NGSIM US-101
geometry, and serves as a test set for models trained on the simulated default (the
``transfer`` stage); nothing trains on it.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from laneintent.data.sites import SiteGeometry, ngsim_geometry
from laneintent.data.sources import Recording

REFERENCE_SITE = "us101"
"""The NGSIM site the sample comes from."""
REFERENCE_RECORDING = "excerpt"
"""Recording name written into the sample's rows (and its windows)."""
REFERENCE_FILE = "us101-excerpt.txt.gz"
RAW_ROWS_FILE = "us101-raw-rows.csv.gz"
"""Raw NGSIM US-101 rows as distributed (8 vehicles around one merge, CSV with a header): the
measure of the tracking noise raw files carry (``README.md``); never trained or scored on."""
RAW_ROWS_RECORDING = "raw-rows"


def reference_sample_path() -> Path:
    """Path of the shipped sample file (inside the installed package)."""
    return Path(str(resources.files(__package__).joinpath(REFERENCE_FILE)))


def raw_rows_path() -> Path:
    """Path of the shipped raw-rows file (inside the installed package)."""
    return Path(str(resources.files(__package__).joinpath(RAW_ROWS_FILE)))


def reference_geometry() -> SiteGeometry:
    """The NGSIM US-101 geometry (lane borders, auxiliary lane, ramps) of the sample."""
    return ngsim_geometry(REFERENCE_SITE)


def load_reference_sample(path: str | Path | None = None) -> Recording:
    """The real sample as a canonical trajectory table (SI units, validated).

    Parameters
    ----------
    path
        An NGSIM text file (plain or ``.gz``) to read instead of the shipped sample.
    """
    from laneintent.data.sources.ngsim.format import normalise, read_ngsim_text

    source = Path(path) if path is not None else reference_sample_path()
    table, repairs = normalise(read_ngsim_text(source), site=REFERENCE_SITE,
                               recording=REFERENCE_RECORDING, path=source,
                               valid_lanes=reference_geometry().lane_ids)
    return Recording(site=REFERENCE_SITE, recording=REFERENCE_RECORDING, table=table,
                     repairs=dict(repairs))


def load_raw_rows(path: str | Path | None = None) -> Recording:
    """The shipped raw NGSIM rows (:data:`RAW_ROWS_FILE`) as a canonical trajectory table.

    Read by the NGSIM CSV parser and the same normaliser as the sample. The file's
    ``Global_Time`` lost its precision (saved through a spreadsheet); nothing here reads it,
    time is ``Frame_ID``.

    Parameters
    ----------
    path
        A gzipped CSV of NGSIM US-101 rows with a header to read instead.
    """
    import gzip

    from laneintent.data.sources.ngsim.files import read_portal_csv
    from laneintent.data.sources.ngsim.format import normalise

    source = Path(path) if path is not None else raw_rows_path()
    raw = read_portal_csv(source, data=gzip.decompress(source.read_bytes()))
    table, repairs = normalise(raw, site=REFERENCE_SITE, recording=RAW_ROWS_RECORDING,
                               path=source, valid_lanes=reference_geometry().lane_ids)
    return Recording(site=REFERENCE_SITE, recording=RAW_ROWS_RECORDING, table=table,
                     repairs=dict(repairs))
