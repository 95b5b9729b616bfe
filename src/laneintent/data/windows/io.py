"""Window and trajectory files, and the modelling view of windows (:class:`WindowSet`).

:class:`WindowWriter` streams window tables (:func:`laneintent.data.schema.window_schema`) into one
Parquet file; :func:`read_windows` reads one back as arrays (:class:`WindowData`, either feature
layout); :func:`load_window_set` concatenates the windows of several files into a
:class:`WindowSet`, and :func:`window_set_from_tables` gives the same from tables built in
memory (no file). :func:`read_trajectories` reads and validates a canonical trajectory file.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from laneintent.data.labels import CLASS_NAMES, LK
from laneintent.data.schema import (
    N_FEATURES,
    N_STATIC_FEATURES,
    STATIC_NAMES,
    validate_trajectories,
    window_schema,
)
from laneintent.data.sites import SiteGeometry
from laneintent.errors import DataError

# ---------------------------------------------------------------------------------------------
# Window files


class WindowWriter:
    """Streams window tables into one Parquet file, one row group per table.

    Statistics are kept for the identifier columns only (filters on ``split``/``label``/
    ``recording`` can skip row groups); the feature columns are written without dictionary.
    """

    def __init__(self, path: str | Path, steps: int, compression: str = "zstd",
                 layout: str = "binary") -> None:
        schema = window_schema(steps, layout)
        id_columns = schema.names[: schema.names.index(STATIC_NAMES[0])]
        self._writer = pq.ParquetWriter(
            path, schema,
            compression=compression,
            compression_level=1 if compression == "zstd" else None,
            use_dictionary=["site", "recording", "label", "split"],
            write_statistics=id_columns,
        )
        self.rows = 0

    def write(self, table: pa.Table) -> None:
        if table.num_rows:
            self._writer.write_table(table, row_group_size=table.num_rows)
            self.rows += table.num_rows

    def close(self) -> None:
        self._writer.close()

    def __enter__(self) -> WindowWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class WindowData:
    """A window file read back: identifiers, features ``(N, T, 36)``, static ``(N, 7)``."""

    meta: pa.Table
    """Every column before the features (ids, label, ttlc, split, lane, SV ids)."""
    features: np.ndarray
    static: np.ndarray

    @property
    def labels(self) -> np.ndarray:
        """Label codes ``(N,)`` int8 (0 LCL, 1 LK, 2 LCR)."""
        return self.meta.column("label_code").to_numpy()


def read_windows(path: str | Path, filters: list | None = None) -> WindowData:
    """Read a window file (either feature layout) into a :class:`WindowData`.

    Features come back as float32 ``(N, T, 36)``, static one-hot as float32 ``(N, 7)``.
    ``filters`` go to :func:`pyarrow.parquet.read_table`, e.g. ``[("split", "=", "train")]``.
    """
    try:
        table = pq.read_table(path, filters=filters)
    except FileNotFoundError:
        raise DataError("window file not found", path=path) from None
    except (pa.ArrowInvalid, OSError) as exc:
        raise DataError(f"not a readable Parquet file: {exc}", path=path) from None
    return window_data(table, path)


def window_data(table: pa.Table, path: str | Path | None = None) -> WindowData:
    """A window table — read from a file or built in memory — as a :class:`WindowData`.

    ``path`` names the table's file in a :class:`~laneintent.errors.DataError`.
    """
    steps, layout, expected = _window_layout(table, path)
    n = table.num_rows
    if layout == "binary":
        features = _binary_features(table, steps)
    else:
        first_feature = expected.names.index(STATIC_NAMES[-1]) + 1
        features = _column_features(table, steps, expected.names[first_feature:])
    static = np.zeros((n, N_STATIC_FEATURES), dtype=np.float32)
    for i, name in enumerate(STATIC_NAMES):
        static[:, i] = table.column(name).to_numpy()
    meta = table.select(expected.names[: expected.names.index(STATIC_NAMES[0])])
    return WindowData(meta=meta, features=features.reshape(n, steps, N_FEATURES), static=static)


def _window_layout(table: pa.Table, path: str | Path | None) -> tuple[int, str, pa.Schema]:
    """Steps, feature layout and expected schema of a window table; checks its columns."""
    metadata = table.schema.metadata or {}
    try:
        steps = int(metadata[b"laneintent.steps"])
        layout = metadata[b"laneintent.feature_layout"].decode()
        expected = window_schema(steps, layout)
    except (KeyError, ValueError):
        raise DataError("not a window table (no laneintent schema metadata)", path=path) from None
    if table.column_names != expected.names:
        bad = next((a for a, b in zip(table.column_names, expected.names, strict=False)
                    if a != b), None)
        raise DataError("columns differ from the window schema", path=path, column=bad)
    return steps, layout, expected


def _binary_features(table: pa.Table, steps: int) -> np.ndarray:
    """``(N, T * 36)`` float32 features of a binary-layout table (one copy per chunk)."""
    features = np.empty((table.num_rows, steps * N_FEATURES), dtype=np.float32)
    at = 0
    for chunk in table.column("features").chunks:
        if len(chunk) == 0:
            continue
        width = chunk.type.byte_width
        raw = np.frombuffer(chunk.buffers()[1], dtype=np.uint8,
                            count=(chunk.offset + len(chunk)) * width)
        values = raw[chunk.offset * width:].view("<f4").reshape(len(chunk), -1)
        features[at:at + len(chunk)] = values
        at += len(chunk)
    return features


def _column_features(table: pa.Table, steps: int, names: Sequence[str]) -> np.ndarray:
    """``(N, T * 36)`` float32 features of a columns-layout table."""
    n = table.num_rows
    features = np.empty((n, steps * N_FEATURES), dtype=np.float32)
    block = 8192  # transpose in blocks that stay in cache
    for lo in range(0, n, block):
        part = table.slice(lo, block).select(names)
        features[lo:lo + part.num_rows] = np.stack(
            [column.to_numpy() for column in part.columns], axis=1)
    return features


def _strings(codes: np.ndarray, names: Sequence[str]) -> pa.Array:
    """``names[codes]`` as an Arrow string array, built from buffers (no per-value work)."""
    encoded = [name.encode() for name in names]
    lengths = np.array([len(e) for e in encoded], dtype=np.int32)
    width = int(lengths.max())
    table = np.zeros((len(names), width), dtype=np.uint8)
    for i, e in enumerate(encoded):
        table[i, : len(e)] = np.frombuffer(e, dtype=np.uint8)
    codes = np.asarray(codes, dtype=np.intp)
    offsets = np.zeros(len(codes) + 1, dtype=np.int32)
    np.cumsum(lengths[codes], out=offsets[1:])
    used = np.arange(width)[None, :] < lengths[codes][:, None]
    data = table[codes][used]
    return pa.StringArray.from_buffers(len(codes), pa.py_buffer(offsets), pa.py_buffer(data))


# ---------------------------------------------------------------------------------------------
# The modelling view


@dataclass(frozen=True)
class WindowSet:
    """Windows as arrays; every array has ``N`` rows.

    ``sequences (N, T, 36)`` float32, ``static (N, 7)`` float32, ``labels (N,)`` codes,
    ``ttlc (N,)`` seconds, ``vehicles (N,)`` keys ``site/recording/id`` (bootstrap groups and
    vehicle-level validation splits), ``sites (N,)``; ``frames (N,)`` the last history frame
    of each window where known (window files; with ``vehicles`` and ``ttlc`` it names each
    window's lane-change event).
    """

    sequences: np.ndarray
    static: np.ndarray
    labels: np.ndarray
    ttlc: np.ndarray
    vehicles: np.ndarray
    sites: np.ndarray
    frames: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.labels)

    def take(self, index: np.ndarray) -> WindowSet:
        return WindowSet(self.sequences[index], self.static[index], self.labels[index],
                         self.ttlc[index], self.vehicles[index], self.sites[index],
                         None if self.frames is None else self.frames[index])

    def event_keys(self) -> np.ndarray:
        """``(N,)`` key of each lane-change window's event, ``vehicle@frame`` of the lane
        change (last history frame + TTLC); ``""`` for LK windows."""
        if self.frames is None:
            raise ValueError("these windows carry no frames")
        change = self.frames.astype(np.int64) + np.rint(self.ttlc * 10).astype(np.int64)
        keys = np.char.add(np.char.add(self.vehicles.astype(str), "@"), change.astype(str))
        return np.where(self.labels != LK, keys, "")

    def class_counts(self) -> dict[str, int]:
        return {name: int(np.sum(self.labels == code))
                for code, name in enumerate(CLASS_NAMES)}


def load_window_set(paths: Sequence[str | Path], split: str | None) -> WindowSet:
    """Concatenate the ``split`` (``train``/``test``/None = all) windows of several files."""
    parts = []
    for path in paths:
        filters = None if split is None else [("split", "=", split)]
        parts.append(_window_set(read_windows(path, filters=filters)))
    if not parts:
        raise ValueError("no window files given")
    joined = _concatenate(parts)
    if len(joined) == 0:
        raise DataError(f"no {split or ''} windows in {', '.join(map(str, paths))}".replace(
            "  ", " "))
    return joined


def window_set_from_tables(tables: Iterable[pa.Table], schema: pa.Schema,
                           source: str = "the window tables") -> WindowSet:
    """All windows of window tables built in memory (e.g.
    :meth:`laneintent.data.windows.extract.RecordingWindows.tables`), as one :class:`WindowSet`.

    The same arrays as writing the tables with :class:`WindowWriter` and reading the file with
    ``load_window_set([path], None)``, without the file. ``schema`` is the tables' window schema
    (it types an empty result); ``source`` names them in the error for no windows.
    """
    parts = list(tables)
    table = pa.concat_tables(parts) if parts else schema.empty_table()
    joined = _concatenate([_window_set(window_data(table))])
    if len(joined) == 0:
        raise DataError(f"no windows in {source}")
    return joined


def _window_set(data: WindowData) -> WindowSet:
    """The modelling view of one window table's arrays; vehicles keyed ``site/recording/id``."""
    meta = data.meta
    site = meta.column("site").to_numpy(zero_copy_only=False).astype(str)
    recording = meta.column("recording").to_numpy(zero_copy_only=False).astype(str)
    vehicle = meta.column("vehicle_id").to_numpy().astype(str)
    keys = np.char.add(np.char.add(np.char.add(site, "/"), np.char.add(recording, "/")),
                       vehicle)
    return WindowSet(data.features, data.static, data.labels.astype(np.int64),
                     meta.column("ttlc").to_numpy().astype(np.float64), keys, site,
                     meta.column("frame").to_numpy().astype(np.int64))


def _concatenate(parts: Sequence[WindowSet]) -> WindowSet:
    return WindowSet(*(np.concatenate([getattr(p, f) for p in parts]) for f in
                       ("sequences", "static", "labels", "ttlc", "vehicles", "sites", "frames")))


# ---------------------------------------------------------------------------------------------
# Trajectory files


def read_trajectories(path: str | Path, geometry: SiteGeometry) -> pa.Table:
    """Read and validate one canonical trajectory file of ``geometry``'s site.

    Any problem (unreadable file, schema violation, lane id unknown to the geometry, another
    site's data) is a one-line :class:`~laneintent.errors.DataError` naming the file.
    """
    try:
        table = pq.read_table(path)
    except FileNotFoundError:
        raise DataError("trajectory file not found", path=path) from None
    except (pa.ArrowInvalid, OSError) as exc:
        raise DataError(f"not a readable Parquet file: {exc}", path=path) from None
    table = validate_trajectories(table, path, geometry.lane_ids)
    site = table.column("site")[0].as_py()
    if site != geometry.site:
        raise DataError(f"site {site!r} in a {geometry.site!r} recording", path=path, row=0,
                        column="site")
    return table


__all__ = [
    "WindowData",
    "WindowSet",
    "WindowWriter",
    "load_window_set",
    "read_trajectories",
    "read_windows",
    "window_data",
    "window_set_from_tables",
]
