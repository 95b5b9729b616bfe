"""The one NGSIM parsing and normalising path, shared by real data and the simulator.

Raw rows come from :func:`read_ngsim_text` (the original whitespace-separated, header-less
``trajectories-*.txt`` files) or :func:`read_portal_csv` (CSV from the US DOT portal, header
names in any case). Both return a :class:`pandas.DataFrame` whose columns are
:data:`NGSIM_COLUMNS` (values still as the file had them: numbers, or strings where a column
holds anything else), plus ``line`` (the 1-based line number in the file, header = line 1 for
CSV) and, for portal CSV, any of :data:`PORTAL_EXTRA_COLUMNS` the file has. The readers check
the file's structure (columns, field counts, blank lines); :func:`normalise` checks the values
and builds the canonical table (:data:`laneintent.data.schema.TRAJECTORY_SCHEMA`, SI units). A UTF-8
byte-order mark at the start of a file is ignored.

Repairs and errors
------------------
What the loader fixes is counted in the ``repairs`` mapping :func:`normalise` returns (it ends
up in ``metrics/download.json``) and logged. ``duplicate_rows_dropped`` is always there; the
other keys only when their count is not zero:

``duplicate_rows_dropped``
    Rows equal in all 18 columns (after number parsing, so ``"1,234.5"`` equals ``1234.5``) to
    another row; one of them is kept. The portal export repeats rows (REFERENCE.md: ~21.5 % of
    one US-101 export). Duplicates are dropped before the frame order of a text file is
    checked, so a copy that stands before its original is dropped, not "frames go backwards".
``header_lines_skipped``
    A text file's first line naming the 18 NGSIM columns (some redistributed copies have one).
``other_location_rows_dropped``
    Rows of a portal CSV export whose ``location`` is another site
    (:func:`laneintent.data.sources.ngsim.read_local`, counted on the first recording of that
    export; the log names the locations).
``single_row_tracks_dropped``
    Vehicles with a single row (after de-duplication): no velocity, no lane change, no window
    can come from them. The log names them.
``frame_gaps``, ``frames_missing_in_gaps``
    Places where a vehicle's frames jump by more than one, and how many frames are missing in
    all. The rows are kept as they are (nothing is interpolated); the gap masks itself
    downstream, as no window spans missing frames (``short_history`` in
    :mod:`laneintent.data.windows`). The log names the vehicles and gaps.

Trailing blank lines at the end of a file are ignored (not bad data). Everything else is a
:class:`~laneintent.errors.DataError` naming the file, the line in the original file and the
column: a missing or extra column (or a line with too few / too many fields, as in a file cut
mid-line: "17 fields, expected 18"), a blank line inside the file, an empty file, an empty
cell, NaN or infinity, a value that is not a number (thousands separators ``1,234.5`` are
numbers), a non-integer in an integer column, a negative id or frame, an unknown lane id or
vehicle class, a physically implausible value (:func:`laneintent.data.schema.plausible_ranges`:
e.g. a speed of 1e30 ft/s, a negative speed, a ``Local_X`` beside the site's road), a file in
metres instead of feet (median ``v_Length`` below
:data:`~laneintent.data.schema.MIN_MEDIAN_LENGTH_M`: "looks like metres, expected feet"), two
different rows for the same (vehicle, frame), and -- for files in the original text order -- a
vehicle whose frames go backwards in file order. Among bad cells the first in file order is
reported (line, then column). Portal rows arrive in ``:id`` order, which is not time order, so
they are only sorted (``check_file_order=False``).
"""

from __future__ import annotations

import csv
import io
import logging
import re
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import IO

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.csv as pa_csv

from laneintent.artifacts import atomic_path
from laneintent.data.schema import (
    FEET,
    MIN_MEDIAN_LENGTH_M,
    TRAJECTORY_SCHEMA,
    VEHICLE_CLASSES,
    plausible_ranges,
    validate_trajectories,
)
from laneintent.data.sites import SITES, SiteGeometry, ngsim_geometry
from laneintent.errors import DataError

log = logging.getLogger(__name__)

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

_FILE_UNITS = {
    "Local_X": "ft", "Local_Y": "ft", "v_Length": "ft", "v_Width": "ft", "v_Vel": "ft/s",
    "v_Acc": "ft/s^2", "Space_Headway": "ft", "Time_Headway": "s",
}
"""Units of the range-checked NGSIM columns, for messages (values are reported as in the file)."""

REPAIR_KEYS = ("duplicate_rows_dropped", "header_lines_skipped", "other_location_rows_dropped",
               "single_row_tracks_dropped", "frame_gaps", "frames_missing_in_gaps")
"""Every repair count the loader reports (module docstring); a recording lists those that
happened, the download stage's site totals list all."""

REPAIRS_ATTR = "laneintent_repairs"
"""Key in a raw frame's :attr:`pandas.DataFrame.attrs` under which a reader counts what it
repaired (``{"header_lines_skipped": 1}``); :func:`normalise` adds it to its ``repairs``."""

_KEY_COLUMNS = frozenset({"vehicle_id", "frame_id"})
_MAX_LISTED = 5
"""Vehicles / gaps named in one log line."""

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
        Columns :data:`NGSIM_COLUMNS` (raw values) and ``line`` (1-based line number). A first
        line naming the NGSIM columns is skipped and counted in ``attrs[REPAIRS_ATTR]``
        (``header_lines_skipped``), which :func:`normalise` reports.

    Raises
    ------
    DataError
        Empty file, a line with too few (missing column, truncated line) or too many (extra
        column) fields, or a blank line inside the file.
    """
    name = str(path)
    try:
        raw = pd.read_csv(_open(path, data), sep=r"\s+", header=None, na_filter=False,
                          skip_blank_lines=False, low_memory=False, encoding="utf-8-sig")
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
    skipped = 0
    if str(raw.iat[0, 0]).strip().lower() == "vehicle_id":
        # Some redistributed copies carry a header line; accept it if it is the NGSIM one.
        header = [str(v).strip().lower() for v in raw.iloc[0, : len(NGSIM_COLUMNS)]]
        for got, want, column in zip(header, PORTAL_COLUMNS, NGSIM_COLUMNS, strict=True):
            if got != want:
                raise DataError(f"header names {got!r} where {column!r} belongs", path=name,
                                row=1, column=column)
        raw = raw.iloc[1:]
        skipped = 1
        log.info("%s: line 1 names the NGSIM columns; skipped as a header", name)
    raw = _check_cells_present(raw, list(NGSIM_COLUMNS), name, header_fields=None)
    raw.attrs[REPAIRS_ATTR] = {"header_lines_skipped": skipped} if skipped else {}
    return raw


def _raise_field_count(path: str | Path, data: bytes | None, name: str) -> None:
    """Raise the DataError for the first line of a text file whose field count is not 18."""
    expected = len(NGSIM_COLUMNS)
    raw_bytes = data if data is not None else Path(path).read_bytes()
    lines = raw_bytes.decode("utf-8-sig", errors="replace").splitlines()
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


def csv_header_problem(first_line: str, *, data_fields: int = 1) -> str | None:
    """Why the first line of a CSV file cannot be a portal header, or None if it may be one.

    Recognised: the portal's column names separated by ``;``, tabs or ``|`` (a spreadsheet's
    "CSV" in some locales), and a first line of at least ``data_fields`` numbers, most of its
    fields (an export without its header line). Anything else (other names) is for the header
    checks of :func:`read_portal_csv`.
    """
    line = first_line.lstrip("\ufeff").strip()
    if not line:
        return None
    if set(_split_fields(line, ",")) >= _KEY_COLUMNS:
        return None
    for separator, what in ((";", "';'"), ("\t", "tabs"), ("|", "'|'")):
        if set(_split_fields(line, separator)) >= _KEY_COLUMNS:
            return f"fields are separated by {what}, expected ','"
    separator = max(",;\t|", key=line.count)
    fields = _split_fields(line, separator)
    numbers = sum(_is_number(field) for field in fields)
    # Mostly numbers (an export may end with text columns such as location): data.
    if numbers >= data_fields and 2 * numbers >= len(fields):
        return ("no header line: line 1 holds data, expected the portal column names "
                "(vehicle_id, frame_id, ...)")
    return None


def _split_fields(line: str, separator: str) -> list[str]:
    fields = next(csv.reader([line], delimiter=separator), [])
    return [field.strip().strip('"').strip().lower() for field in fields]


def _is_number(text: str) -> bool:
    try:
        float(text.replace(",", ""))
    except ValueError:
        return False
    return True


def _first_line(path: str | Path, data: bytes | None) -> str:
    if data is not None:
        head = data[:100_000]
    else:
        with open(path, "rb") as handle:
            head = handle.readline(100_000)
    return head.decode("utf-8-sig", errors="replace").split("\n", 1)[0]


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
        Empty file, no header line, another separator than ``,``, a missing, unknown or
        repeated column in the header, a line with more or fewer fields than the header, or a
        blank line inside the file.
    """
    name = str(path)
    try:
        problem = csv_header_problem(_first_line(path, data))
    except FileNotFoundError:
        raise DataError("file not found", path=name) from None
    if problem is not None:
        raise DataError(problem, path=name, row=1)
    try:
        raw = pd.read_csv(_open(path, data), na_filter=False, skip_blank_lines=False,
                          low_memory=False, encoding="utf-8-sig")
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
    """Drop trailing blank lines; raise for the first interior blank line or line cut short.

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
    # A short line: empty from some column through the last one. A blank line is one too;
    # whichever comes first in the file is reported.
    trailing_empty = np.flip(np.logical_and.accumulate(np.flip(empty, axis=1), axis=1), axis=1)
    short = trailing_empty[:, -1]
    if short.any():
        i = int(np.flatnonzero(short)[0])
        line = int(raw["line"].iat[i])
        if blank[i]:
            raise DataError("blank line inside the file", path=name, row=line,
                            column=columns[0])
        count = int(np.argmax(trailing_empty[i]))
        if header_fields is None:
            what = f"{count} fields, expected {len(NGSIM_COLUMNS)}: missing column"
        else:
            what = (f"{count} fields, expected {header_fields} (as in the header): missing "
                    "column or empty last cells")
        raise DataError(f"{what} (file cut short?)", path=name, row=line,
                        column=columns[count])
    return raw


# ---------------------------------------------------------------------------------------------
# number parsing


def _row_ref(raw: pd.DataFrame, position: int, path: str | Path) -> tuple[str, int]:
    """(file, line) of the row at ``position`` for error messages."""
    line = int(raw["line"].iat[position]) if "line" in raw.columns else position + 1
    file = str(raw["file"].iat[position]) if "file" in raw.columns else str(path)
    return file, line


def _parse_column(series: pd.Series) -> tuple[np.ndarray, int | None, str]:
    """A raw column as float64 (NaN where a cell is bad), the first bad row and what is wrong.

    Returns ``(values, None, "")`` when every cell is a finite number.
    """
    if pd.api.types.is_numeric_dtype(series.dtype) and not pd.api.types.is_bool_dtype(
            series.dtype):
        values = series.to_numpy(dtype=np.float64)
        bad = ~np.isfinite(values)
        if not bad.any():
            return values, None, ""
        i = int(np.flatnonzero(bad)[0])
        what = "missing value (NaN)" if np.isnan(values[i]) else (
            f"not a finite number ({values[i]})")
        return np.where(bad, np.nan, values), i, what
    # pyarrow's string kernels: ~10x faster than pandas' on a million cells.
    text = pc.utf8_trim_whitespace(pa.array(series.astype(str), pa.string()))
    numbers = text
    malformed = None
    has_comma = pc.match_substring(text, ",")
    if pc.any(has_comma).as_py():
        malformed = pc.and_(has_comma, pc.invert(pc.match_substring_regex(
            text, _THOUSANDS.pattern))).to_numpy(zero_copy_only=False)
        numbers = pc.replace_substring(text, ",", "")
    try:
        values = pc.cast(numbers, pa.float64()).to_numpy(zero_copy_only=False)
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        # Some cell is not a number; mark them all (slow path, errors only).
        values = pd.to_numeric(pd.Series(numbers.to_numpy(zero_copy_only=False)),
                               errors="coerce").to_numpy(dtype=np.float64)
    bad = ~np.isfinite(values)
    if malformed is not None:
        bad |= malformed
    if not bad.any():
        return values, None, ""
    i = int(np.flatnonzero(bad)[0])
    cell = text[i].as_py()
    if cell == "":
        what = "empty value"
    elif malformed is not None and malformed[i]:
        what = f"not a number: {cell!r}"
    elif cell.lower() in ("nan", "na", "n/a", "null", "none", "-nan", "+nan"):
        what = f"missing value ({cell!r})"
    elif np.isinf(values[i]):
        what = f"not a finite number ({cell!r})"
    else:
        what = f"not a number: {cell!r}"
    return np.where(bad, np.nan, values), i, what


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
    values, bad, what = _parse_column(raw[column])
    if bad is not None:
        file, line = _row_ref(raw, bad, path)
        raise DataError(what, path=file, row=line, column=column)
    return values


def parse_columns(raw: pd.DataFrame, columns: Iterable[str], *,
                  path: str | Path) -> dict[str, np.ndarray]:
    """Several raw columns as float64 (see :func:`parse_numeric`).

    Raises
    ------
    DataError
        For the first bad cell in file order: the earliest row, and in it the first of
        ``columns`` -- not the first bad cell of the first column.
    """
    problems = _Problems(raw, path, list(columns))
    values = {}
    for column in problems.columns:
        values[column], bad, what = _parse_column(raw[column])
        if bad is not None:
            problems.add_at(bad, column, what)
    problems.raise_first()
    return values


class _Problems:
    """Collects bad cells of several checks; reports the first in file order (row, column)."""

    def __init__(self, raw: pd.DataFrame, path: str | Path, columns: list[str]) -> None:
        self.raw = raw
        self.path = path
        self.columns = columns
        self.first: tuple[int, int, str, str] | None = None
        self.first_is_range = False

    def add_at(self, position: int, column: str, message: str, *, range_: bool = False) -> None:
        key = (position, self.columns.index(column))
        # Strictly earlier only: of two problems in one cell the first check's message wins.
        if self.first is None or key < self.first[:2]:
            self.first = (*key, column, message)
            self.first_is_range = range_

    def add(self, bad: np.ndarray, column: str, describe: Callable[[int], str], *,
            range_: bool = False) -> None:
        """Record the first ``bad`` row of ``column``; ``describe(row)`` says what is wrong.

        ``range_`` marks a plausibility problem (which a file in metres explains better).
        """
        if bad.any():
            position = int(np.argmax(bad))
            if self.first is None or (position, self.columns.index(column)) < self.first[:2]:
                self.add_at(position, column, describe(position), range_=range_)

    def raise_first(self) -> None:
        if self.first is not None:
            position, _, column, message = self.first
            file, line = _row_ref(self.raw, position, self.path)
            raise DataError(message, path=file, row=line, column=column)


# ---------------------------------------------------------------------------------------------
# normalising


def normalise(raw: pd.DataFrame, *, site: str, recording: str, path: str | Path,
              valid_lanes: Iterable[int], check_file_order: bool = True,
              geometry: SiteGeometry | None = None) -> tuple[pa.Table, dict[str, int]]:
    """Check raw NGSIM rows and turn them into the canonical trajectory table (SI units).

    See the module docstring for what is repaired and what is an error.

    Parameters
    ----------
    raw
        Rows from :func:`read_ngsim_text` or :func:`read_portal_csv` (columns
        :data:`NGSIM_COLUMNS`, any case; ``line``; optionally ``file`` naming each row's file;
        portal extra columns are ignored). Row order is file order. What the reader repaired
        (``raw.attrs[REPAIRS_ATTR]``) is added to ``repairs``.
    site, recording
        Written into every row (``us101`` / ``0750am-0805am``).
    path
        File named in error messages (rows without a ``file`` column).
    valid_lanes
        Allowed Lane_ID values for the site (``SiteGeometry.lane_ids``).
    check_file_order
        Require every vehicle's frames to increase in file order (the original text files);
        ``False`` for sources whose row order means nothing (portal ``:id`` order).
    geometry
        The road whose width bounds ``Local_X`` (:func:`~laneintent.data.schema.plausible_ranges`);
        default :func:`~laneintent.data.sites.ngsim_geometry` of ``site`` (wide enough for the
        simulated layout too), no lateral check for a site that has none.

    Returns
    -------
    table : pyarrow.Table
        :data:`~laneintent.data.schema.TRAJECTORY_SCHEMA`, sorted by (vehicle_id, frame),
        validated by :func:`~laneintent.data.schema.validate_trajectories`.
    repairs : dict[str, int]
        ``{"duplicate_rows_dropped": n}`` and, where not zero, ``header_lines_skipped``,
        ``single_row_tracks_dropped``, ``frame_gaps``, ``frames_missing_in_gaps`` (and what
        the reader counted).

    Raises
    ------
    DataError
        Naming the file, the line in the original file and the column.
    """
    repairs_by_reader = dict(raw.attrs.get(REPAIRS_ATTR, {}))
    raw = _ngsim_named(raw, path)
    if raw.empty:
        raise DataError("no data rows", path=path, row=1)
    if geometry is None and site in SITES:
        geometry = ngsim_geometry(site)
    lanes = np.array(sorted(set(int(v) for v in valid_lanes)))
    values = _checked_values(raw, path, lanes, geometry)
    _check_feet(raw, values["v_Length"], path)

    vehicle = values["Vehicle_ID"].astype(np.int64)
    frame = values["Frame_ID"].astype(np.int64)
    kept, duplicates = _unique_rows(raw, values, vehicle, frame, path, check_file_order)
    kept, single_rows = _drop_single_rows(raw, kept, vehicle, path)
    gaps, missing = _report_gaps(raw, kept, vehicle, frame, path)

    n = len(kept)
    arrays: dict[str, pa.Array] = {
        "site": pa.array([site], pa.string()).take(np.zeros(n, dtype=np.int64)),
        "recording": pa.array([recording], pa.string()).take(np.zeros(n, dtype=np.int64)),
    }
    for ngsim_name, (canonical, factor) in _CANONICAL.items():
        field = TRAJECTORY_SCHEMA.field(canonical)
        column = values[ngsim_name][kept]
        if pa.types.is_integer(field.type):
            arrays[canonical] = pa.array(column.astype(np.int64)).cast(field.type)
        else:
            arrays[canonical] = pa.array(column * factor).cast(field.type)
    table = pa.Table.from_arrays([arrays[f.name] for f in TRAJECTORY_SCHEMA],
                                 schema=TRAJECTORY_SCHEMA)
    table = validate_trajectories(table, path, lanes.tolist())
    repairs = {"duplicate_rows_dropped": duplicates}
    counted = {**repairs_by_reader, "single_row_tracks_dropped": single_rows,
               "frame_gaps": gaps, "frames_missing_in_gaps": missing}
    # Only counts that are not zero: a clean file reports just the duplicate count.
    repairs.update({key: int(count) for key, count in counted.items() if count})
    return table, repairs


def _checked_values(raw: pd.DataFrame, path: str | Path, lanes: np.ndarray,
                    geometry: SiteGeometry | None) -> dict[str, np.ndarray]:
    """Every NGSIM column as float64; a DataError for the first bad cell in file order."""
    problems = _Problems(raw, path, list(NGSIM_COLUMNS))
    values: dict[str, np.ndarray] = {}
    for name in NGSIM_COLUMNS:
        values[name], bad, what = _parse_column(raw[name])
        if bad is not None:
            problems.add_at(bad, name, what)
    # Cells that did not parse are NaN now; the checks below flag them again in the same cell,
    # where the parse message, recorded first, wins.
    for name in NGSIM_COLUMNS:
        column = values[name]
        if name in INTEGER_COLUMNS:
            problems.add(column != np.round(column), name,
                         lambda i, c=column: f"not an integer ({c[i]:g})")
        if name in NON_NEGATIVE_COLUMNS:
            problems.add(column < 0, name, lambda i, c=column: f"negative value ({c[i]:g})")
        if name in ("Vehicle_ID", "Frame_ID", "Preceding", "Following", "Total_Frames"):
            problems.add(column > _INT32_MAX, name,
                         lambda i, c=column: f"too large for an id ({c[i]:g})")
    lane = values["Lane_ID"]
    problems.add(~np.isin(lane, lanes), "Lane_ID",
                 lambda i: f"unknown lane id {lane[i]:g} (allowed: {lanes.tolist()})")
    v_class = values["v_Class"]
    problems.add(~np.isin(v_class, VEHICLE_CLASSES), "v_Class",
                 lambda i: f"unknown vehicle class {v_class[i]:g} (allowed: 1, 2, 3)")
    ranges = plausible_ranges(geometry)
    for name, unit in _FILE_UNITS.items():
        canonical, factor = _CANONICAL[name]
        if canonical not in ranges:
            continue
        low, high = (bound / factor for bound in ranges[canonical])
        where = f" on the {geometry.site} road" if name == "Local_X" and geometry else ""
        column = values[name]
        problems.add((column < low) | (column > high), name,
                     lambda i, c=column, lo=low, hi=high, u=unit, w=where: _implausible(
                         c[i], lo, hi, u, w), range_=True)
    if problems.first_is_range:
        # A file in metres makes some value implausible (a 2.5 ft wide motorcycle becomes
        # 0.76 "ft"); say so rather than name that value.
        _check_feet(raw, values["v_Length"], path)
    problems.raise_first()
    return values


def _implausible(value: float, low: float, high: float, unit: str, where: str) -> str:
    plausible = f"plausible{where}: {low:.4g} to {high:.4g} {unit}"
    if value < 0 <= low:
        return f"negative value ({value:g} {unit}; {plausible})"
    return f"implausible value {value:g} {unit} ({plausible})"


def _check_feet(raw: pd.DataFrame, length: np.ndarray, path: str | Path) -> None:
    """A DataError when the vehicle lengths say the file is in metres, not feet."""
    threshold = MIN_MEDIAN_LENGTH_M / FEET
    median = float(np.median(length))
    if median < threshold:
        i = int(np.argmax(length < threshold))
        file, line = _row_ref(raw, i, path)
        raise DataError(f"median vehicle length {median:g} ft is implausibly small (cars are "
                        f"~15 ft long; below {threshold:g} ft): looks like metres, expected "
                        "feet", path=file, row=line, column="v_Length")


def _unique_rows(raw: pd.DataFrame, values: dict[str, np.ndarray], vehicle: np.ndarray,
                 frame: np.ndarray, path: str | Path,
                 check_file_order: bool) -> tuple[np.ndarray, int]:
    """Positions of the rows kept, sorted by (vehicle, frame), and the exact duplicates dropped.

    Two different rows for one (vehicle, frame) are an error; with ``check_file_order`` so are
    frames that go backwards in file order once the exact duplicates are gone.
    """
    # Sorted by (vehicle, frame); lexsort is stable, so ties keep file order.
    order = np.lexsort((frame, vehicle))
    first = np.ones(len(order), dtype=bool)  # first row of each (vehicle, frame) in `order`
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
            first[pairs + 1] = False
    duplicates = int((~first).sum())
    kept = order[first]
    if check_file_order and len(kept) > 1:
        if duplicates:
            kept = _copies_in_file_order(order, first, vehicle, kept)
        _check_frames_forward(raw, kept, vehicle, frame, path)
    return kept, duplicates


def _copies_in_file_order(order: np.ndarray, first: np.ndarray, vehicle: np.ndarray,
                          kept: np.ndarray) -> np.ndarray:
    """Of exact copies, keep the ones that put each vehicle's frames in file order.

    Keeping the first occurrence fails when a copy stands before its original (a block
    repeated early). Only vehicles whose first occurrences go backwards and that have copies
    are looked at: their frames, in order, each take the earliest copy after the previous
    frame's row (greedy, so the order is found whenever one exists). Where none exists the
    first occurrence stays, and :func:`_check_frames_forward` reports it.
    """
    kept_vehicle = vehicle[kept]
    backwards = (kept_vehicle[1:] == kept_vehicle[:-1]) & (np.diff(kept) < 0)
    if not backwards.any():
        return kept
    group = np.cumsum(first) - 1  # index into `kept` of each row of `order`
    with_copies = set(vehicle[order[~first]].tolist())
    sorted_vehicle = vehicle[order]
    kept = kept.copy()
    for v in np.unique(kept_vehicle[1:][backwards]).tolist():
        if v not in with_copies:
            continue
        start, stop = np.searchsorted(sorted_vehicle, v), np.searchsorted(sorted_vehicle, v,
                                                                          side="right")
        starts = start + np.flatnonzero(first[start:stop])
        last = -1
        for begin, end in zip(starts.tolist(), [*starts[1:].tolist(), int(stop)], strict=True):
            candidates = order[begin:end]  # positions of one (vehicle, frame), ascending
            k = int(np.searchsorted(candidates, last, side="right"))
            pick = int(candidates[k] if k < len(candidates) else candidates[0])
            kept[group[begin]] = pick
            last = max(last, pick)
    return kept


def _check_frames_forward(raw: pd.DataFrame, kept: np.ndarray, vehicle: np.ndarray,
                          frame: np.ndarray, path: str | Path) -> None:
    """A DataError for the first row (in file order) whose frame is below its vehicle's last."""
    in_file_order = np.sort(kept)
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


def _listing(items: list[str]) -> str:
    more = len(items) - _MAX_LISTED
    return ", ".join(items[:_MAX_LISTED]) + (f" and {more} more" if more > 0 else "")


def _drop_single_rows(raw: pd.DataFrame, kept: np.ndarray, vehicle: np.ndarray,
                      path: str | Path) -> tuple[np.ndarray, int]:
    """``kept`` without the vehicles that have one row only, and how many there were."""
    track_vehicle = vehicle[kept]
    starts = np.flatnonzero(np.r_[True, track_vehicle[1:] != track_vehicle[:-1]])
    lengths = np.diff(np.append(starts, len(kept)))
    single = starts[lengths == 1]
    if not len(single):
        return kept, 0
    if len(single) == len(starts):
        raise DataError(f"every vehicle has a single row ({len(starts)} vehicles): no "
                        "trajectories", path=path, column="Vehicle_ID")
    named = [f"vehicle {vehicle[kept[i]]} (line {_row_ref(raw, int(kept[i]), path)[1]})"
             for i in single.tolist()]
    log.info("%s: %d single-row track(s) dropped: %s", path, len(single), _listing(named))
    keep = np.ones(len(kept), dtype=bool)
    keep[single] = False
    return kept[keep], len(single)


def _report_gaps(raw: pd.DataFrame, kept: np.ndarray, vehicle: np.ndarray, frame: np.ndarray,
                 path: str | Path) -> tuple[int, int]:
    """Count (and log) the places where a vehicle's frames jump; the rows stay as they are."""
    track_vehicle, track_frame = vehicle[kept], frame[kept]
    step = np.diff(track_frame)
    gaps = np.flatnonzero((track_vehicle[1:] == track_vehicle[:-1]) & (step > 1))
    if not len(gaps):
        return 0, 0
    missing = int((step[gaps] - 1).sum())
    named = [f"vehicle {track_vehicle[i]}: {step[i] - 1} frame(s) missing after frame "
             f"{track_frame[i]} (line {_row_ref(raw, int(kept[i]), path)[1]})"
             for i in gaps.tolist()]
    log.info("%s: %d frame gap(s), %d frames missing in all; kept as gaps (no window spans "
             "one): %s", path, len(gaps), missing, _listing(named))
    return len(gaps), missing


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
