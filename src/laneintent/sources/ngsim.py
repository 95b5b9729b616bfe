"""Real NGSIM trajectories: the US DOT data portal (``ngsim``) and files a user has (``local``).

Portal (:func:`download_portal`): dataset ``8ect-6jqj`` through its SODA API,
``{base_url}/resource/{dataset}.csv`` filtered by ``location``, paged with ``$limit`` /
``$offset`` in ``$order=:id``. Every page is streamed to ``<cache_dir>/<site>/page-<offset>.csv``
(atomically, so a file there is complete); a rerun after an interruption skips the finished
pages. 429 and 5xx answers, dropped connections and connections cut mid-page are retried with
exponential backoff. A server that cannot be reached at all (offline, DNS failure) is one clear
error at the first request.

Both sources then go through :mod:`laneintent.sources.ngsim_format`: portal rows are split into
the three 15-minute periods by ``global_time - 100 ms * frame_id`` (vehicle and frame ids
restart in every period, and US-101's periods overlap by ~90 s, so neither time nor ids alone
separate them; REFERENCE.md), each period is de-duplicated and normalised.
"""

from __future__ import annotations

import json
import logging
import re
import time
import zipfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path

import numpy as np
import pandas as pd
import requests
import urllib3.exceptions
from pandas.api.types import union_categoricals
from tqdm import tqdm

from laneintent.artifacts import atomic_path, write_json
from laneintent.config import PortalConfig
from laneintent.errors import DataError, LaneintentError
from laneintent.sites import NGSIM_LOCATION, RECORDINGS, ngsim_geometry
from laneintent.sources import Recording
from laneintent.sources.ngsim_format import (
    NGSIM_COLUMNS,
    PORTAL_COLUMNS,
    normalise,
    parse_numeric,
    read_ngsim_text,
    read_portal_csv,
)

log = logging.getLogger(__name__)

FRAME_MS = 100
"""NGSIM frame period: 10 Hz."""

PERIOD_GAP_MS = 60_000
"""Period starts (``global_time - 100 ms * frame_id``) further apart than this are different
periods; NGSIM's periods start >= 13 minutes apart, a period's own start wobbles by < 1 s."""

KNOWN_PERIOD_STARTS: dict[str, tuple[int | None, ...]] = {
    "us101": (1118846979700, None, None),
    "i80": (1113433200000, 1113436800000, 1113437700000),
}
"""Period starts (epoch ms) per site in :data:`~laneintent.sites.RECORDINGS` order, where known
(REFERENCE.md); they place the periods of an export that lacks some of them."""

SITE_ZIPS = {"us101": "US-101-LosAngeles-CA.zip", "i80": "I-80-Emeryville-CA.zip"}
"""The per-site archives on the dataset page."""

MAX_RETRY_AFTER_S = 600.0
"""Longest wait a server's ``Retry-After`` can impose."""

_RETRY_STATUSES = frozenset({429, 500, 502, 503, 504})
_TRAJECTORY_NAME = re.compile(r"trajectories-(.+)\.(txt|csv)$", re.IGNORECASE)
_CHUNK_BYTES = 1 << 16


# ---------------------------------------------------------------------------------------------
# HTTP


class _Retryable(Exception):
    """A failed attempt worth repeating (HTTP 429/5xx, dropped or cut connection)."""

    def __init__(self, reason: str, retry_after: float | None = None) -> None:
        super().__init__(reason)
        self.retry_after = retry_after


def _is_unreachable(exc: requests.exceptions.RequestException) -> bool:
    """Whether the connection could not be opened at all (DNS failure, refused, no route)."""
    if isinstance(exc, requests.exceptions.ConnectTimeout):
        return True
    return any(isinstance(c, urllib3.exceptions.NewConnectionError) for c in _causes(exc))


def _causes(exc: BaseException) -> Iterator[BaseException]:
    """``exc`` and what caused it (urllib3 keeps causes in ``reason``), at most 10 deep."""
    cause: BaseException | None = exc
    for _ in range(10):
        if cause is None:
            return
        yield cause
        reason = getattr(cause, "reason", None)
        cause = reason if isinstance(reason, BaseException) else (
            cause.__cause__ or cause.__context__)


def _reason(exc: BaseException) -> str:
    """A short one-line reason for a requests/urllib3 failure."""
    for cause in _causes(exc):
        if isinstance(cause, urllib3.exceptions.NameResolutionError):
            return "name resolution failed (offline?)"
        if isinstance(cause, urllib3.exceptions.NewConnectionError):
            return " ".join(str(cause).split(": ", 1)[-1].split())
    text = " ".join(str(exc).split())
    return text[:300] or type(exc).__name__


@dataclass
class PortalClient:
    """GET with retries for the portal.

    Parameters
    ----------
    config
        ``max_retries`` extra attempts per request, sleeping ``backoff_s * 2**attempt`` (or the
        server's ``Retry-After``, up to :data:`MAX_RETRY_AFTER_S`, whichever is longer) in
        between; ``timeout_s`` per attempt.
    sleep
        Injected for tests.
    """

    config: PortalConfig
    sleep: Callable[[float], None] = time.sleep
    _reached: bool = False

    def __post_init__(self) -> None:
        self.session = requests.Session()

    def download(self, url: str, params: dict[str, str], target: Path) -> None:
        """Stream the answer to ``url`` into ``target`` atomically."""

        def attempt() -> None:
            with self.session.get(url, params=params, stream=True,
                                  timeout=self.config.timeout_s) as response:
                self._check(response, url)
                with atomic_path(target) as tmp, open(tmp, "wb") as handle:
                    for chunk in response.iter_content(_CHUNK_BYTES):
                        handle.write(chunk)

        self._with_retries(url, attempt)

    def get_text(self, url: str, params: dict[str, str]) -> str:
        """The answer to ``url`` as text."""
        result: list[str] = []

        def attempt() -> None:
            response = self.session.get(url, params=params, timeout=self.config.timeout_s)
            self._check(response, url)
            result.append(response.text)

        self._with_retries(url, attempt)
        return result[0]

    def _check(self, response: requests.Response, url: str) -> None:
        self._reached = True
        status = response.status_code
        if status in _RETRY_STATUSES or status >= 500:
            retry_after = response.headers.get("Retry-After", "")
            seconds = float(retry_after) if retry_after.strip().isdigit() else None
            raise _Retryable(f"HTTP {status}", seconds)
        if status != 200:
            body = " ".join(response.text.split())[:200]
            raise LaneintentError(f"portal answered HTTP {status} for {url}: {body}")

    def _with_retries(self, url: str, attempt: Callable[[], None]) -> None:
        retries = self.config.max_retries
        for number in range(retries + 1):
            try:
                attempt()
                return
            except _Retryable as exc:
                reason, retry_after = str(exc), exc.retry_after
            except (requests.exceptions.ConnectionError, requests.exceptions.Timeout,
                    requests.exceptions.ChunkedEncodingError,
                    urllib3.exceptions.ProtocolError) as exc:
                if _is_unreachable(exc) and not self._reached:
                    # Nothing answered yet: offline or a wrong URL; retrying only delays this.
                    raise LaneintentError(f"cannot reach {url}: {_reason(exc)}") from None
                reason, retry_after = f"connection failed: {_reason(exc)}", None
            except requests.exceptions.RequestException as exc:
                raise LaneintentError(f"request to {url} failed: {_reason(exc)}") from None
            if number == retries:
                raise LaneintentError(f"giving up on {url} after {retries + 1} attempts: "
                                      f"{reason}")
            delay = max(self.config.backoff_s * 2**number,
                        min(retry_after or 0.0, MAX_RETRY_AFTER_S))
            log.info("%s: %s; retrying in %.1f s", url, reason, delay)
            self.sleep(delay)


# ---------------------------------------------------------------------------------------------
# portal


def resource_url(config: PortalConfig) -> str:
    """The SODA CSV endpoint of the dataset."""
    return f"{config.base_url.rstrip('/')}/resource/{config.dataset}.csv"


def fetch_pages(site: str, config: PortalConfig,
                client: PortalClient | None = None) -> list[Path]:
    """Download (or reuse) every page of ``site``'s rows; return the page files in order.

    A page file exists only once complete, so pages already in ``cache_dir/<site>`` are kept.
    The cache remembers the query it was made with (``query.json``); pages of another query
    (other page size, dataset or URL) are discarded.
    """
    client = client or PortalClient(config)
    url = resource_url(config)
    where = f"location='{NGSIM_LOCATION[site]}'"
    query = {"url": url, "where": where, "select": ",".join(PORTAL_COLUMNS),
             "page_size": config.page_size}
    cache = Path(config.cache_dir) / site
    cache.mkdir(parents=True, exist_ok=True)
    manifest = cache / "query.json"
    if manifest.exists():
        try:
            previous = json.loads(manifest.read_text())
        except ValueError:
            previous = None
        if previous != query:
            log.info("%s: cached pages were made by another query; downloading again", cache)
            for stale in cache.glob("page-*.csv"):
                stale.unlink()
    write_json(query, manifest)
    for partial in cache.glob(".page-*.tmp"):  # left by a run that was killed mid-page
        partial.unlink()

    total = _row_count(client, url, where)
    pages: list[Path] = []
    with tqdm(total=total, unit=" rows", unit_scale=True, desc=f"{site} portal") as progress:
        offset = 0
        while True:
            page = cache / f"page-{offset}.csv"
            params = {"$select": query["select"], "$where": where, "$order": ":id",
                      "$limit": str(config.page_size), "$offset": str(offset)}
            rows = _fetch_page(client, url, params, page, offset, total)
            pages.append(page)
            progress.update(rows)
            if rows < config.page_size:
                return pages
            offset += config.page_size


def _fetch_page(client: PortalClient, url: str, params: dict[str, str], page: Path,
                offset: int, total: int | None) -> int:
    """Make sure ``page`` holds its complete page; return its number of rows.

    A page shorter than the page size ends the download, so a page cut short without the
    connection reporting it (no Content-Length, a proxy) would silently lose rows. With the
    row count known, a short page that is not the last one is fetched again.
    """
    config = client.config
    for attempt in range(config.max_retries + 1):
        if not page.exists():
            client.download(url, params, page)
        rows = _data_lines(page)
        if rows > config.page_size:
            raise DataError(f"page has {rows} rows, more than the page size "
                            f"{config.page_size}", path=page)
        expected = config.page_size if total is None else min(config.page_size,
                                                                max(total - offset, 0))
        if total is None or rows >= expected:
            return rows
        page.unlink()
        if attempt < config.max_retries:
            delay = config.backoff_s * 2**attempt
            log.info("%s: %d rows, expected %d; fetching it again in %.1f s", page, rows,
                     expected, delay)
            client.sleep(delay)
    raise LaneintentError(f"giving up on {url} after {config.max_retries + 1} attempts: the "
                          f"page at offset {offset} keeps arriving short ({rows} of {expected} "
                          "rows)")


def _row_count(client: PortalClient, url: str, where: str) -> int | None:
    """How many rows the query has, for the progress bar; None if the server will not say."""
    try:
        text = client.get_text(url, {"$select": "count(*)", "$where": where})
    except LaneintentError as exc:
        if str(exc).startswith("cannot reach"):
            raise
        log.info("row count unavailable: %s", exc)
        return None
    lines = [line.strip().strip('"') for line in text.splitlines() if line.strip()]
    try:
        return int(lines[1].replace(",", ""))
    except (IndexError, ValueError):
        return None


def _data_lines(page: Path) -> int:
    """Data rows in a page file: non-empty lines after the header."""
    with open(page, "rb") as handle:
        lines = sum(1 for line in handle if line.strip())
    return max(lines - 1, 0)


def download_portal(site: str, config: PortalConfig,
                    client: PortalClient | None = None) -> Iterator[Recording]:
    """The three recordings of ``site`` from the US DOT portal (see the module docstring).

    Parameters
    ----------
    site
        ``us101`` or ``i80``.
    config
        Portal URL, dataset, paging, retries and cache directory.
    client
        HTTP client (tests pass one to count requests).

    Yields
    ------
    Recording
        One per 15-minute period, in :data:`~laneintent.sites.RECORDINGS` order, with
        ``repairs["duplicate_rows_dropped"]``.
    """
    pages = fetch_pages(site, config, client)
    raw = _concat_pages([_numeric_page(read_portal_csv(page), page) for page in pages])
    source = Path(config.cache_dir) / site
    yield from _split_periods(raw, site, source)


def _numeric_page(raw: pd.DataFrame, path: Path) -> pd.DataFrame:
    """Parse a page's numbers right away: many pages of strings would not fit in memory."""
    out = pd.DataFrame({name: parse_numeric(raw, name, path=path) for name in NGSIM_COLUMNS})
    out["line"] = raw["line"].to_numpy()
    out["file"] = pd.Categorical.from_codes(np.zeros(len(raw), dtype=np.int8),
                                            categories=[str(path)])
    return out


def _concat_pages(frames: list[pd.DataFrame]) -> pd.DataFrame:
    """Stack parsed pages, keeping the per-row ``file`` column categorical (cheap)."""
    files = union_categoricals([frame["file"] for frame in frames])
    out = pd.concat([frame.drop(columns="file") for frame in frames], ignore_index=True)
    out["file"] = files
    return out


def _split_periods(raw: pd.DataFrame, site: str, source: str | Path) -> Iterator[Recording]:
    """Split portal rows into the site's periods by their start time; normalise each."""
    if raw.empty:
        raise DataError(f"no rows for {site}", path=source)
    global_time = parse_numeric(raw, "Global_Time", path=source)
    frame_id = parse_numeric(raw, "Frame_ID", path=source)
    start = global_time - FRAME_MS * frame_id
    starts = np.unique(start)
    boundaries = np.flatnonzero(np.diff(starts) > PERIOD_GAP_MS)
    first_starts = np.concatenate([starts[:1], starts[boundaries + 1]])
    period_of_cluster = _place_periods(site, first_starts, source)
    period = period_of_cluster[np.searchsorted(first_starts, start, side="right") - 1]
    lanes = ngsim_geometry(site).lane_ids
    for index, recording in enumerate(RECORDINGS[site]):
        if not (period == index).any():
            continue
        rows = raw.loc[period == index].reset_index(drop=True)
        table, repairs = normalise(rows, site=site, recording=recording, path=source,
                                   valid_lanes=lanes, check_file_order=False)
        log.info("%s/%s: %d portal rows, %d exact duplicates dropped", site, recording,
                 len(rows), repairs["duplicate_rows_dropped"])
        yield Recording(site=site, recording=recording, table=table, repairs=repairs,
                        figures={"source_rows": len(rows)})


def _place_periods(site: str, first_starts: np.ndarray, source: str | Path) -> np.ndarray:
    """Index into ``RECORDINGS[site]`` of each period found (starts sorted in time).

    All periods present: time order. Fewer: each must match a known start
    (:data:`KNOWN_PERIOD_STARTS`) within :data:`PERIOD_GAP_MS`.
    """
    names = RECORDINGS[site]
    if len(first_starts) == len(names):
        return np.arange(len(names))
    placed = []
    for found in first_starts:
        matches = [i for i, known in enumerate(KNOWN_PERIOD_STARTS[site])
                   if known is not None and abs(found - known) <= PERIOD_GAP_MS]
        if len(first_starts) > len(names) or not matches:
            raise DataError(
                f"{site}: rows fall into {len(first_starts)} periods by global_time - 100 ms "
                f"* frame_id (starts {[int(s) for s in first_starts]} ms), which cannot be "
                f"matched to the {len(names)} recordings {list(names)}",
                path=source, column="Global_Time")
        placed.append(matches[0])
    return np.array(placed)


# ---------------------------------------------------------------------------------------------
# local files


@dataclass(frozen=True)
class _TextFile:
    """An original per-recording file, on disk or inside a zip."""

    name: str
    read: Callable[[], pd.DataFrame]


def read_local(path: Path, site: str) -> Iterator[Recording]:
    """The recordings of ``site`` found in ``path`` (a directory or a single file).

    Understood: the original ``trajectories-<period>.txt`` files, the per-site zips
    (``US-101-LosAngeles-CA.zip``, ``I-80-Emeryville-CA.zip``; members ``trajectories-*.txt``
    anywhere inside, also inside nested zips, read in memory without extracting), and portal
    CSV exports (rows of other locations are skipped by their ``location`` column; a CSV
    without one is used when its name mentions the site). Text files win over zip members, and
    both over portal rows, when they hold the same recording.

    Yields
    ------
    Recording
        In :data:`~laneintent.sites.RECORDINGS` order, for each period found.

    Raises
    ------
    DataError
        ``path`` does not exist or holds nothing for ``site``; any bad input in the files.
    """
    path = Path(path)
    if not path.exists():
        raise DataError("download.path does not exist", path=path)
    candidates = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    texts: dict[str, _TextFile] = {}
    zipped: dict[str, _TextFile] = {}
    csvs: list[Path] = []
    for candidate in candidates:
        suffix = candidate.suffix.lower()
        match = _TRAJECTORY_NAME.search(candidate.name)
        if match and match.group(1) in RECORDINGS[site] and suffix == ".txt":
            texts.setdefault(match.group(1), _TextFile(
                str(candidate), lambda c=candidate: read_ngsim_text(c)))
        elif suffix == ".zip":
            try:
                with zipfile.ZipFile(candidate) as archive:
                    _zip_members(archive, str(candidate), site, zipped, candidate)
            except zipfile.BadZipFile:
                raise DataError("not a readable zip file", path=candidate) from None
        elif suffix == ".csv":
            csvs.append(candidate)

    found: dict[str, _TextFile] = {}
    for recording in RECORDINGS[site]:
        if recording in texts:
            found[recording] = texts[recording]
        elif recording in zipped:
            found[recording] = zipped[recording]
    portal = _portal_rows(csvs, site) if len(found) < len(RECORDINGS[site]) else None
    if not found and portal is None:
        expected = ", ".join(f"trajectories-{r}.txt" for r in RECORDINGS[site])
        raise DataError(f"nothing for {site} here: expected {expected}, {SITE_ZIPS[site]} or a "
                        f"portal CSV with location '{NGSIM_LOCATION[site]}'", path=path)
    from_portal: dict[str, Recording] = {}
    if portal is not None:
        rows, source = portal
        from_portal = {rec.recording: rec for rec in _split_periods(rows, site, source)
                       if rec.recording not in found}
    lanes = ngsim_geometry(site).lane_ids
    for recording in RECORDINGS[site]:
        if recording in found:
            text = found[recording]
            log.info("%s/%s: reading %s", site, recording, text.name)
            table, repairs = normalise(text.read(), site=site, recording=recording,
                                       path=text.name, valid_lanes=lanes)
            yield Recording(site=site, recording=recording, table=table, repairs=repairs,
                            figures={"source_rows": table.num_rows
                                     + repairs["duplicate_rows_dropped"]})
        elif recording in from_portal:
            yield from_portal[recording]
        else:
            log.warning("%s: no data for recording %s in %s", site, recording, path)


def _zip_members(archive: zipfile.ZipFile, name: str, site: str,
                 found: dict[str, _TextFile], outer: Path, depth: int = 0) -> None:
    """Register ``trajectories-*.txt`` members of ``site`` (also inside nested zips)."""
    for member in sorted(archive.namelist()):
        base = member.rsplit("/", 1)[-1]
        match = _TRAJECTORY_NAME.search(base)
        if match and match.group(2).lower() == "txt" and match.group(1) in RECORDINGS[site]:
            if match.group(1) in found:
                continue
            display = f"{name}:{member}"
            found[match.group(1)] = _TextFile(display, _zip_reader(outer, name, member, display))
        elif base.lower().endswith(".zip") and depth < 3:
            try:
                with zipfile.ZipFile(BytesIO(archive.read(member))) as nested:
                    _zip_members(nested, f"{name}:{member}", site, found, outer, depth + 1)
            except zipfile.BadZipFile:
                raise DataError("not a readable zip file", path=f"{name}:{member}") from None


def _zip_reader(outer: Path, name: str, member: str, display: str) -> Callable[[], pd.DataFrame]:
    """Read one text member (the path ``name`` may run through nested zips) when called."""
    chain = name.split(":")[1:]

    def read() -> pd.DataFrame:
        archive = zipfile.ZipFile(outer)
        try:
            for inner in chain:
                archive = zipfile.ZipFile(BytesIO(archive.read(inner)))
            data = archive.read(member)
        finally:
            archive.close()
        return read_ngsim_text(display, data=data)

    return read


def _portal_rows(csvs: list[Path], site: str) -> tuple[pd.DataFrame, str] | None:
    """This site's rows of all portal CSV files, numbers parsed; None if there are none."""
    frames = []
    names = []
    tokens = {site, NGSIM_LOCATION[site], NGSIM_LOCATION[site].replace("-", "")}
    for csv in csvs:
        if not _looks_like_portal_csv(csv):
            log.info("%s: not an NGSIM portal export (no vehicle_id, frame_id); skipped", csv)
            continue
        raw = read_portal_csv(csv)
        if "location" in raw.columns:
            location = raw["location"].astype(str).str.strip().str.lower()
            raw = raw.loc[(location == NGSIM_LOCATION[site]).to_numpy()].reset_index(drop=True)
        elif not any(token in csv.name.lower() for token in tokens):
            log.info("%s: no location column and the name does not mention %s; skipped",
                     csv, site)
            continue
        if raw.empty:
            continue
        frames.append(_numeric_page(raw, csv))
        names.append(str(csv))
    if not frames:
        return None
    source = names[0] if len(names) == 1 else ", ".join(names)
    return _concat_pages(frames), source


def _looks_like_portal_csv(path: Path) -> bool:
    """Whether the header names the NGSIM key columns (other CSVs in the folder are skipped)."""
    with open(path, "rb") as handle:
        header = handle.readline(100_000).decode("utf-8", errors="replace").lower()
    names = {name.strip().strip('"').strip() for name in header.split(",")}
    return {"vehicle_id", "frame_id"} <= names
