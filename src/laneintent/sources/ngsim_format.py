"""The one NGSIM parsing and normalising path, shared by real data and the simulator.

Raw rows come from :func:`read_ngsim_text` (the original whitespace-separated, header-less
``trajectories-*.txt`` files) or :func:`read_portal_csv` (CSV from the US DOT portal, header
names in any case). Both return a :class:`pandas.DataFrame` whose columns are
:data:`NGSIM_COLUMNS` (values still as the file had them: numbers, or strings where a column
holds anything else), plus ``line`` (the 1-based line number in the file, header = line 1 for
CSV) and, for portal CSV, any of :data:`PORTAL_EXTRA_COLUMNS` the file has. The readers check
the file's structure (columns, field counts, blank lines); :func:`normalise` checks the values
and builds the canonical table (:data:`laneintent.schema.TRAJECTORY_SCHEMA`, SI units).

Repairs and errors
------------------
What the normaliser silently fixes is counted in the ``repairs`` mapping it returns:

``duplicate_rows_dropped``
    Rows equal in all 18 columns (after number parsing, so ``"1,234.5"`` equals ``1234.5``) to
    an earlier row; the first occurrence in file order is kept. The portal export repeats rows
    (REFERENCE.md: ~21.5 % of one US-101 export).

Trailing blank lines at the end of a file are ignored (not bad data). Everything else is a
:class:`~laneintent.errors.DataError` naming the file, the line in the original file and the
column: a missing or extra column (or a line with too few / too many fields, as in a file cut
mid-line), a blank line inside the file, an empty file, an empty cell, NaN or infinity, a value
that is not a number (thousands separators ``1,234.5`` are numbers), a non-integer in an
integer column, a negative id or frame, an unknown lane id or vehicle class, two different rows
for the same (vehicle, frame), and -- for files in the original text order -- a vehicle whose
frames go backwards in file order. Portal rows arrive in ``:id`` order, which is not time
order, so they are only sorted (``check_file_order=False``).
"""

from __future__ import annotations

import io
import re
from collections.abc import Iterable
from pathlib import Path
from typing import IO

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pa_csv

from laneintent.artifacts import atomic_path
from laneintent.errors import DataError
from laneintent.schema import FEET, TRAJECTORY_SCHEMA, VEHICLE_CLASSES, validate_trajectories

NGSIM_COLUMNS: tuple[str, ...] = (
    "Vehicle_ID", "Frame_ID", "Total_Frames", "Global_Time", "Local_X", "Local_Y",
    "Global_X", "Global_Y", "v_Length", "v_Width", "v_Class", "v_Vel", "v_Acc", "Lane_ID",
    "Preceding", "Following", "Space_Headway", "Time_Headway",
)
"""The 18 columns of the original NGSIM trajectory files, in file order."""

PORTAL_COLUMNS: tuple[str, ...] = tuple(name.lower() for name in NGSIM_COLUMNS)
"""The same columns as the US DOT portal names them."""

PORTAL_EXTRA_COLUMNS: tuple[str, ...] = (
    "o_zone", "d_zone", "int_id", "section_id", "direction", "movement", "location",
)
"""Further portal columns a CSV export may carry; kept by the reader, ignored by the normaliser."""

INTEGER_COLUMNS = frozenset({
    "Vehicle_ID", "Frame_ID", "Total_Frames", "Global_Time", "v_Class", "Lane_ID", "Preceding",
    "Following",
})
"""NGSIM columns that hold integers (ids, frames, epoch ms, classes, lanes)."""

NON_NEGATIVE_COLUMNS = frozenset({
    "Vehicle_ID", "Frame_ID", "Total_Frames", "Global_Time", "Preceding", "Following",
})

_CANONICAL: dict[str, tuple[str, float]] = {
    # NGSIM column: (canonical column, factor to SI)
    "Vehicle_ID": ("vehicle_id", 1.0),
    "Frame_ID": ("frame", 1.0),
    "Global_Time": ("global_time", 1.0),
    "Local_X": ("local_x", FEET),
    "Local_Y": ("local_y", FEET),
    "v_Length": ("length", FEET),
    "v_Width": ("width", FEET),
    "v_Class": ("v_class", 1.0),
    "v_Vel": ("speed", FEET),
    "v_Acc": ("acceleration", FEET),
    "Lane_ID": ("lane_id", 1.0),
    "Preceding": ("preceding", 1.0),
    "Following": ("following", 1.0),
    "Space_Headway": ("space_headway", FEET),
    "Time_Headway": ("time_headway", 1.0),
}
"""How each kept NGSIM column becomes a canonical one; Total_Frames, Global_X/Y are dropped."""

_TEXT_DECIMALS = 3
"""Decimals written for real-valued columns: 0.001 ft = 0.3 mm, below any tracking noise."""

_INT32_MAX = 2**31 - 1
_THOUSANDS = re.compile(r"^[+-]?\d{1,3}(,\d{3})+(\.\d*)?([eE][+-]?\d+)?$")
_FIELD_COUNT_ERROR = re.compile(r"Expected (\d+) fields in line (\d+), saw (\d+)")


# ---------------------------------------------------------------------------------------------
# writing


def write_ngsim_text(frame: pd.DataFrame, path: str | Path) -> None:
    """Write rows in the original NGSIM ``.txt`` format, atomically.

    Parameters
    ----------
    frame
        One row per (vehicle, frame) with at least the :data:`NGSIM_COLUMNS` (NGSIM names and
        units: feet, ft/s, ft/s^2, epoch ms); other columns are ignored. Rows are written in
        the order given.
    path
        Target file; it appears complete or not at all.

    Raises
    ------
    ValueError
        A column is missing, or an integer column holds a non-integer or NaN (a bug in the
        caller, not bad input data).
    """
    missing = [c for c in NGSIM_COLUMNS if c not in frame.columns]
    if missing:
        raise ValueError(f"write_ngsim_text: missing column(s) {missing}")
    arrays = []
    for name in NGSIM_COLUMNS:
        values = frame[name].to_numpy()
        if name in INTEGER_COLUMNS:
            as_float = values.astype(np.float64)
            if not np.all(np.isfinite(as_float)) or np.any(as_float != np.round(as_float)):
                raise ValueError(f"write_ngsim_text: column {name} must hold integers")
            arrays.append(pa.array(values.astype(np.int64)))
        else:
            arrays.append(pa.array(np.round(values.astype(np.float64), _TEXT_DECIMALS)))
    table = pa.Table.from_arrays(arrays, names=list(NGSIM_COLUMNS))
    options = pa_csv.WriteOptions(include_header=False, delimiter=" ", quoting_style="none")
    with atomic_path(path) as tmp:
        pa_csv.write_csv(table, tmp, options)


# ---------------------------------------------------------------------------------------------
# reading


def _open(path: str | Path, data: bytes | None) -> str | Path | IO[bytes]:
    return io.BytesIO(data) if data is not None else path


def read_ngsim_text(path: str | Path, *, data: bytes | None = None) -> pd.DataFrame:
    """Read an original NGSIM trajectory file (whitespace-separated, no header).

    Parameters
    ----------
    path
        The file; when ``data`` is given, only the name used in error messages (e.g.
        ``"US-101-LosAngeles-CA.zip:.../trajectories-0750am-0805am.txt"``).
    data
        The file's bytes, for files read from an archive.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`NGSIM_COLUMNS` (raw values) and ``line`` (1-based line number).

    Raises
    ------
    DataError
        Empty file, a line with too few (missing column, truncated line) or too many (extra
        column) fields, or a blank line inside the file.
    """
    name = str(path)
    try:
        raw = pd.read_csv(_open(path, data), sep=r"\s+", header=None, na_filter=False,
                          skip_blank_lines=False, low_memory=False)
    except pd.errors.EmptyDataError:
        raise DataError("empty file: no data rows", path=name, row=1) from None
    except pd.errors.ParserError:
        # Field counts differ between lines; find the first odd line the slow way.
        _raise_field_count(path, data, name)
        raise  # pragma: no cover - _raise_field_count always raises here
    except FileNotFoundError:
        raise DataError("file not found", path=name) from None
    if raw.shape[1] != len(NGSIM_COLUMNS):
        _raise_field_count(path, data, name)
    raw.columns = list(NGSIM_COLUMNS)
    raw["line"] = np.arange(1, len(raw) + 1, dtype=np.int64)
    if str(raw.iat[0, 0]).strip().lower() == "vehicle_id":
        # Some redistributed copies carry a header line; accept it if it is the NGSIM one.
        header = [str(v).strip().lower() for v in raw.iloc[0, : len(NGSIM_COLUMNS)]]
        for got, want, column in zip(header, PORTAL_COLUMNS, NGSIM_COLUMNS, strict=True):
            if got != want:
                raise DataError(f"header names {got!r} where {column!r} belongs", path=name,
                                row=1, column=column)
        raw = raw.iloc[1:]
    return _check_cells_present(raw, list(NGSIM_COLUMNS), name, header_fields=None)


def _raise_field_count(path: str | Path, data: bytes | None, name: str) -> None:
    """Raise the DataError for the first line of a text file whose field count is not 18."""
    expected = len(NGSIM_COLUMNS)
    raw_bytes = data if data is not None else Path(path).read_bytes()
    lines = raw_bytes.decode("utf-8", errors="replace").splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    for number, text in enumerate(lines, start=1):
        count = len(text.split())
        if count == 0:
            raise DataError("blank line inside the file", path=name, row=number,
                            column=NGSIM_COLUMNS[0])
        if count < expected:
            raise DataError(f"{count} fields, expected {expected}: missing column (file cut "
                            "short?)", path=name, row=number, column=NGSIM_COLUMNS[count])
        if count > expected:
            raise DataError(f"{count} fields, expected {expected}: extra column", path=name,
                            row=number, column=f"field {expected + 1}")
    if lines:
        raise DataError("cannot be read as an NGSIM text file", path=name)
    raise DataError("empty file: no data rows", path=name, row=1)


def read_portal_csv(path: str | Path, *, data: bytes | None = None) -> pd.DataFrame:
    """Read a CSV export of the US DOT portal (header names in any case, e.g. ``vehicle_id``).

    Parameters
    ----------
    path
        The file; when ``data`` is given, only the name used in error messages.
    data
        The file's bytes, for files read from an archive.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`NGSIM_COLUMNS` (raw values, renamed to NGSIM spelling), those of
        :data:`PORTAL_EXTRA_COLUMNS` present (lower case) and ``line`` (header = line 1, so the
        first data row is line 2).

    Raises
    ------
    DataError
        Empty file, a missing, unknown or repeated column in the header, a line with more or
        fewer fields than the header, or a blank line inside the file.
    """
    name = str(path)
    try:
        raw = pd.read_csv(_open(path, data), na_filter=False, skip_blank_lines=False,
                          low_memory=False)
    except pd.errors.EmptyDataError:
        raise DataError("empty file: no header and no data rows", path=name, row=1) from None
    except pd.errors.ParserError as exc:
        match = _FIELD_COUNT_ERROR.search(str(exc))
        if match is None:
            raise DataError(f"not a CSV file: {str(exc).strip().splitlines()[-1]}",
                            path=name) from None
        header_fields, line, seen = (int(g) for g in match.groups())
        raise DataError(f"{seen} fields, header has {header_fields}: extra column",
                        path=name, row=line, column=f"field {header_fields + 1}") from None
    except FileNotFoundError:
        raise DataError("file not found", path=name) from None
    header = [str(c) for c in raw.columns]
    lowered = [c.strip().lower() for c in header]
    to_ngsim = dict(zip(PORTAL_COLUMNS, NGSIM_COLUMNS, strict=True))
    seen_names: set[str] = set()
    for original, low in zip(header, lowered, strict=True):
        # pandas renames a repeated header "x" to "x.1".
        renamed_repeat = re.fullmatch(r"(.+)\.\d+", low)
        if low in seen_names or (renamed_repeat and renamed_repeat.group(1) in seen_names):
            raise DataError("column appears twice in the header", path=name, row=1,
                            column=original)
        if low not in to_ngsim and low not in PORTAL_EXTRA_COLUMNS:
            raise DataError("unexpected column (not an NGSIM portal column)", path=name,
                            row=1, column=original)
        seen_names.add(low)
    missing = [c for c in PORTAL_COLUMNS if c not in seen_names]
    if missing:
        raise DataError(f"missing column(s) {missing}", path=name, row=1, column=missing[0])
    raw.columns = [to_ngsim.get(low, low) for low in lowered]
    raw["line"] = np.arange(2, len(raw) + 2, dtype=np.int64)
    raw = _check_cells_present(raw, list(raw.columns[:-1]), name, header_fields=len(header))
    ordered = list(NGSIM_COLUMNS) + [c for c in PORTAL_EXTRA_COLUMNS if c in raw.columns]
    return raw[[*ordered, "line"]]


def _check_cells_present(raw: pd.DataFrame, columns: list[str], name: str,
                         header_fields: int | None) -> pd.DataFrame:
    """Drop trailing blank lines; raise for interior blank lines and lines cut short.

    With ``na_filter=False`` pandas gives ``""`` for missing trailing fields and for empty CSV
    cells; a row whose cells are empty from some column to the end is a short line.
    """
    text_columns = [c for c in columns if not pd.api.types.is_numeric_dtype(raw[c].dtype)]
    if not text_columns:
        if raw.empty:
            raise DataError("empty file: no data rows", path=name, row=1 if header_fields is
                            None else 2)
        return raw
    empty = np.zeros((len(raw), len(columns)), dtype=bool)
    for j, column in enumerate(columns):
        if column in text_columns:
            empty[:, j] = (raw[column] == "").to_numpy(dtype=bool)
    blank = empty.all(axis=1)
    n_rows = len(raw)
    if blank.any():
        # Trailing blank lines are harmless; drop them.
        last_content = np.flatnonzero(~blank)
        n_rows = int(last_content[-1]) + 1 if len(last_content) else 0
        raw = raw.iloc[:n_rows]
        empty = empty[:n_rows]
        blank = blank[:n_rows]
    if n_rows == 0:
        raise DataError("empty file: no data rows", path=name,
                        row=1 if header_fields is None else 2)
    if blank.any():
        i = int(np.flatnonzero(blank)[0])
        raise DataError("blank line inside the file", path=name, row=int(raw["line"].iat[i]),
                        column=columns[0])
    # A short line: empty from some column through the last one.
    trailing_empty = np.flip(np.logical_and.accumulate(np.flip(empty, axis=1), axis=1), axis=1)
    short = trailing_empty[:, -1]
    if short.any():
        i = int(np.flatnonzero(short)[0])
        count = int(np.argmax(trailing_empty[i]))
        if header_fields is None:
            what = f"{count} fields, expected {len(NGSIM_COLUMNS)}: missing column"
        else:
            what = (f"line ends after {count} of {header_fields} fields (or its last cells are "
                    "empty)")
        raise DataError(f"{what} (file cut short?)", path=name, row=int(raw["line"].iat[i]),
                        column=columns[count])
    return raw


# ---------------------------------------------------------------------------------------------
# number parsing


def _row_ref(raw: pd.DataFrame, position: int, path: str | Path) -> tuple[str, int]:
    """(file, line) of the row at ``position`` for error messages."""
    line = int(raw["line"].iat[position]) if "line" in raw.columns else position + 1
    file = str(raw["file"].iat[position]) if "file" in raw.columns else str(path)
    return file, line


def parse_numeric(raw: pd.DataFrame, column: str, *, path: str | Path) -> np.ndarray:
    """One raw column as float64, or a DataError naming the first bad cell.

    Numbers may carry thousands separators (``"1,234.5"``); an empty cell, NaN, infinity or
    anything else that is not a number is an error.

    Parameters
    ----------
    raw
        Rows from :func:`read_ngsim_text` / :func:`read_portal_csv` (``line`` and an optional
        per-row ``file`` column locate errors; without ``line`` rows are numbered from 1).
    column
        NGSIM column name.
    path
        The file named in errors when ``raw`` has no ``file`` column.

    Returns
    -------
    numpy.ndarray
        Shape ``(len(raw),)``, float64, all finite.
    """
    series = raw[column]
    if pd.api.types.is_numeric_dtype(series.dtype) and not pd.api.types.is_bool_dtype(
            series.dtype):
        values = series.to_numpy(dtype=np.float64)
        bad = ~np.isfinite(values)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            file, line = _row_ref(raw, i, path)
            what = "missing value (NaN)" if np.isnan(values[i]) else (
                f"not a finite number ({values[i]})")
            raise DataError(what, path=file, row=line, column=column)
        return values
    # pyarrow's string kernels: ~10x faster than pandas' on a million cells.
    text = pc.utf8_trim_whitespace(pa.array(series.astype(str), pa.string()))
    has_comma = pc.match_substring(text, ",")
    if pc.any(has_comma).as_py():
        malformed = pc.and_(has_comma, pc.invert(pc.match_substring_regex(
            text, _THOUSANDS.pattern)))
        if pc.any(malformed).as_py():
            i = int(pc.index(malformed, True).as_py())
            file, line = _row_ref(raw, i, path)
            raise DataError(f"not a number: {text[i].as_py()!r}", path=file, row=line,
                            column=column)
        text = pc.replace_substring(text, ",", "")
    try:
        values = pc.cast(text, pa.float64()).to_numpy(zero_copy_only=False)
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        # Some cell is not a number; find the first one (slow path, errors only).
        values = pd.to_numeric(pd.Series(text.to_numpy(zero_copy_only=False)),
                               errors="coerce").to_numpy(dtype=np.float64)
    bad = ~np.isfinite(values)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        file, line = _row_ref(raw, i, path)
        cell = text[i].as_py()
        if cell == "":
            what = "empty value"
        elif cell.lower() in ("nan", "na", "n/a", "null", "none", "-nan", "+nan"):
            what = f"missing value ({cell!r})"
        elif np.isinf(values[i]):
            what = f"not a finite number ({cell!r})"
        else:
            what = f"not a number: {cell!r}"
        raise DataError(what, path=file, row=line, column=column)
    return values


# ---------------------------------------------------------------------------------------------
# normalising


def normalise(raw: pd.DataFrame, *, site: str, recording: str, path: str | Path,
              valid_lanes: Iterable[int],
              check_file_order: bool = True) -> tuple[pa.Table, dict[str, int]]:
    """Check raw NGSIM rows and turn them into the canonical trajectory table (SI units).

    See the module docstring for what is repaired and what is an error.

    Parameters
    ----------
    raw
        Rows from :func:`read_ngsim_text` or :func:`read_portal_csv` (columns
        :data:`NGSIM_COLUMNS`, any case; ``line``; optionally ``file`` naming each row's file;
        portal extra columns are ignored). Row order is file order.
    site, recording
        Written into every row (``us101`` / ``0750am-0805am``).
    path
        File named in error messages (rows without a ``file`` column).
    valid_lanes
        Allowed Lane_ID values for the site (``SiteGeometry.lane_ids``).
    check_file_order
        Require every vehicle's frames to increase in file order (the original text files);
        ``False`` for sources whose row order means nothing (portal ``:id`` order).

    Returns
    -------
    table : pyarrow.Table
        :data:`~laneintent.schema.TRAJECTORY_SCHEMA`, sorted by (vehicle_id, frame),
        validated by :func:`~laneintent.schema.validate_trajectories`.
    repairs : dict[str, int]
        ``{"duplicate_rows_dropped": n}``.

    Raises
    ------
    DataError
        Naming the file, the line in the original file and the column.
    """
    raw = _ngsim_named(raw, path)
    if raw.empty:
        raise DataError("no data rows", path=path, row=1)
    values = {name: parse_numeric(raw, name, path=path) for name in NGSIM_COLUMNS}

    for name in NGSIM_COLUMNS:
        column = values[name]
        if name in INTEGER_COLUMNS:
            bad = column != np.round(column)
            _raise_first(raw, bad, path, name, lambda v: f"not an integer ({v:g})", column)
        if name in NON_NEGATIVE_COLUMNS:
            _raise_first(raw, column < 0, path, name, lambda v: f"negative value ({v:g})",
                         column)
        if name in ("Vehicle_ID", "Frame_ID", "Preceding", "Following", "Total_Frames"):
            _raise_first(raw, column > _INT32_MAX, path, name,
                         lambda v: f"too large for an id ({v:g})", column)
    lanes = np.array(sorted(set(int(v) for v in valid_lanes)))
    _raise_first(raw, ~np.isin(values["Lane_ID"], lanes), path, "Lane_ID",
                 lambda v: f"unknown lane id {v:g} (allowed: {lanes.tolist()})",
                 values["Lane_ID"])
    _raise_first(raw, ~np.isin(values["v_Class"], VEHICLE_CLASSES), path, "v_Class",
                 lambda v: f"unknown vehicle class {v:g} (allowed: 1, 2, 3)", values["v_Class"])

    vehicle = values["Vehicle_ID"].astype(np.int64)
    frame = values["Frame_ID"].astype(np.int64)
    # Sorted by (vehicle, frame); ties keep file order, so the first occurrence comes first.
    order = np.lexsort((frame, vehicle))
    keep_sorted = np.ones(len(order), dtype=bool)
    if len(order) > 1:
        same_key = (vehicle[order[1:]] == vehicle[order[:-1]]) & (
            frame[order[1:]] == frame[order[:-1]])
        pairs = np.flatnonzero(same_key)
        if len(pairs):
            earlier, later = order[pairs], order[pairs + 1]
            differs = np.zeros(len(pairs), dtype=bool)
            first_diff = np.full(len(pairs), -1)
            for j, name in enumerate(NGSIM_COLUMNS):
                column = values[name]
                unequal = ~np.isclose(column[earlier], column[later], rtol=1e-12, atol=0.0)
                first_diff = np.where(unequal & ~differs, j, first_diff)
                differs |= unequal
            if differs.any():
                # Report the conflict whose later row comes first in the file.
                k = int(np.flatnonzero(differs)[np.argmin(later[differs])])
                name = NGSIM_COLUMNS[int(first_diff[k])]
                file, line = _row_ref(raw, int(later[k]), path)
                _, other_line = _row_ref(raw, int(earlier[k]), path)
                raise DataError(
                    f"vehicle {vehicle[later[k]]} frame {frame[later[k]]} appears again "
                    f"(first on line {other_line}) with a different value "
                    f"({values[name][earlier[k]]:g} vs {values[name][later[k]]:g})",
                    path=file, row=line, column=name)
            keep_sorted[pairs + 1] = False
    duplicates = int((~keep_sorted).sum())
    order = order[keep_sorted]

    if check_file_order and len(order) > 1:
        in_file_order = np.sort(order)
        by_vehicle = in_file_order[np.argsort(vehicle[in_file_order], kind="stable")]
        same_vehicle = vehicle[by_vehicle[1:]] == vehicle[by_vehicle[:-1]]
        backwards = same_vehicle & (frame[by_vehicle[1:]] < frame[by_vehicle[:-1]])
        if backwards.any():
            offenders = by_vehicle[1:][backwards]
            k = int(np.argmin(offenders))
            position = int(offenders[k])
            previous = int(by_vehicle[:-1][backwards][k])
            file, line = _row_ref(raw, position, path)
            _, previous_line = _row_ref(raw, previous, path)
            raise DataError(
                f"frames go backwards for vehicle {vehicle[position]}: frame "
                f"{frame[position]} after frame {frame[previous]} (line {previous_line})",
                path=file, row=line, column="Frame_ID")

    n = len(order)
    arrays: dict[str, pa.Array] = {
        "site": pa.array([site], pa.string()).take(np.zeros(n, dtype=np.int64)),
        "recording": pa.array([recording], pa.string()).take(np.zeros(n, dtype=np.int64)),
    }
    for ngsim_name, (canonical, factor) in _CANONICAL.items():
        field = TRAJECTORY_SCHEMA.field(canonical)
        column = values[ngsim_name][order]
        if pa.types.is_integer(field.type):
            arrays[canonical] = pa.array(column.astype(np.int64)).cast(field.type)
        else:
            arrays[canonical] = pa.array(column * factor).cast(field.type)
    table = pa.Table.from_arrays([arrays[f.name] for f in TRAJECTORY_SCHEMA],
                                 schema=TRAJECTORY_SCHEMA)
    table = validate_trajectories(table, path, lanes.tolist())
    return table, {"duplicate_rows_dropped": duplicates}


def _ngsim_named(raw: pd.DataFrame, path: str | Path) -> pd.DataFrame:
    """``raw`` with NGSIM column spelling; missing / unknown columns are errors."""
    by_lower = {name.lower(): name for name in NGSIM_COLUMNS}
    renamed: dict[str, str] = {}
    for column in raw.columns:
        key = str(column).strip().lower()
        if key in by_lower:
            renamed[column] = by_lower[key]
        elif key in ("line", "file") or key in PORTAL_EXTRA_COLUMNS:
            continue
        else:
            raise DataError("unexpected column (not an NGSIM column)", path=path,
                            column=str(column))
    missing = [c for c in NGSIM_COLUMNS if c not in renamed.values()]
    if missing:
        raise DataError(f"missing column(s) {missing}", path=path, column=missing[0])
    return raw.rename(columns=renamed)


def _raise_first(raw: pd.DataFrame, bad: np.ndarray, path: str | Path, column: str,
                 describe, values: np.ndarray) -> None:
    """Raise a DataError for the first ``bad`` row (in file order), described by its value."""
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        file, line = _row_ref(raw, i, path)
        raise DataError(describe(values[i]), path=file, row=line, column=column)
