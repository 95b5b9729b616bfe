"""Real NGSIM trajectories: the US DOT data portal (``ngsim``) and files a user has (``local``).

Portal (:func:`download_portal`): dataset ``8ect-6jqj`` through its SODA API,
``{base_url}/resource/{dataset}.csv`` filtered by ``location``, paged with ``$limit`` /
``$offset`` in ``$order=:id``. Every page is streamed to ``<cache_dir>/<site>/page-<offset>.csv``
atomically and only after it has been checked whole (it ends with a line end, parses as a
portal CSV, holds at most a page of rows), so a file there is complete; a rerun after an
interruption skips the finished pages, and a cached page that is not whole is fetched again.
429 (honouring ``Retry-After``) and 5xx answers, dropped connections and connections cut
mid-page are retried with exponential backoff. A server that cannot be reached at all (offline,
DNS failure) is one clear error at the first request.

Completeness: the download succeeds only with evidence that no row is missing. With the row
count (``$select=count(*)``, asked with retries) every page must hold the rows the count leaves
for it. Without it -- and a connection closed early at a line end looks exactly like a short
last page -- the download ends only at a short page that is read twice with as many rows and
is followed by an empty page; otherwise it fails (:class:`~laneintent.errors.LaneintentError`).

Both sources then go through :mod:`laneintent.data.sources.ngsim_format`: portal rows are split into
the three 15-minute periods by ``global_time - 100 ms * frame_id`` (vehicle and frame ids
restart in every period, and US-101's periods overlap by ~90 s, so neither time nor ids alone
separate them; REFERENCE.md), each period is de-duplicated and normalised.
"""

from __future__ import annotations

import email.utils
import json
import logging
import math
import os
import re
import time
import zipfile
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from datetime import datetime, timezone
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
from laneintent.data.sites import NGSIM_LOCATION, RECORDINGS, SITES, ngsim_geometry
from laneintent.data.sources import Recording
from laneintent.data.sources.ngsim_format import (
    NGSIM_COLUMNS,
    PORTAL_COLUMNS,
    csv_header_problem,
    normalise,
    parse_columns,
    parse_numeric,
    read_ngsim_text,
    read_portal_csv,
)
from laneintent.errors import DataError, LaneintentError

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
"""Period starts (epoch ms) per site in :data:`~laneintent.data.sites.RECORDINGS` order, where known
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


class _BadAnswer(_Retryable):
    """An answer that arrived but is not whole (cut inside a line, unreadable): fetch again."""


def _retry_after_s(value: str) -> float | None:
    """Seconds a ``Retry-After`` header asks to wait: delta-seconds or an HTTP date."""
    value = value.strip()
    if not value:
        return None
    try:
        seconds = float(value)
    except ValueError:
        try:
            when = email.utils.parsedate_to_datetime(value)
        except (TypeError, ValueError, IndexError):
            return None
        if when.tzinfo is None:
            when = when.replace(tzinfo=timezone.utc)
        seconds = (when - datetime.now(timezone.utc)).total_seconds()
    return max(seconds, 0.0) if math.isfinite(seconds) else None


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

    def download(self, url: str, params: dict[str, str], target: Path,
                 validate: Callable[[Path], object] | None = None) -> None:
        """Stream the answer to ``url`` into ``target`` atomically.

        ``validate(tmp)`` checks the whole answer before it takes ``target``'s place; when it
        raises :class:`_BadAnswer` the attempt failed and is repeated like a cut connection.
        """

        def attempt() -> None:
            with self.session.get(url, params=params, stream=True,
                                  timeout=self.config.timeout_s) as response:
                self._check(response, url)
                with atomic_path(target) as tmp:
                    with open(tmp, "wb") as handle:
                        for chunk in response.iter_content(_CHUNK_BYTES):
                            handle.write(chunk)
                    if validate is not None:
                        validate(tmp)

        self._with_retries(url, attempt)

    def get_text(self, url: str, params: dict[str, str],
                 validate: Callable[[str], object] | None = None) -> str:
        """The answer to ``url`` as text; ``validate`` as for :meth:`download`."""
        result: list[str] = []

        def attempt() -> None:
            response = self.session.get(url, params=params, timeout=self.config.timeout_s)
            self._check(response, url)
            if validate is not None:
                validate(response.text)
            result.append(response.text)

        self._with_retries(url, attempt)
        return result[0]

    def _check(self, response: requests.Response, url: str) -> None:
        self._reached = True
        status = response.status_code
        if status in _RETRY_STATUSES or status >= 500:
            seconds = _retry_after_s(response.headers.get("Retry-After", ""))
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

    Raises
    ------
    LaneintentError
        The rows cannot be shown complete (see the module docstring), or a request keeps
        failing.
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
    # Left by a run that was killed mid-page or mid-check.
    for partial in [*cache.glob(".page-*.tmp"), *cache.glob(".recheck-*.tmp"),
                    *cache.glob("recheck-*.csv")]:
        partial.unlink()

    def params_at(offset: int) -> dict[str, str]:
        return {"$select": query["select"], "$where": where, "$order": ":id",
                "$limit": str(config.page_size), "$offset": str(offset)}

    total = _row_count(client, url, where)
    asked_again = False
    pages: list[Path] = []
    received = 0
    with tqdm(total=total, unit=" rows", unit_scale=True, desc=f"{site} portal") as progress:
        offset = 0
        while True:
            page = cache / f"page-{offset}.csv"
            rows = _fetch_page(client, url, params_at(offset), page, offset, total)
            if rows < config.page_size and total is None:
                # This looks like the end; without a count that has to be shown. Ask again
                # first (once: every ask may cost max_retries backoffs): it may answer now.
                if not asked_again:
                    total = _row_count(client, url, where)
                    asked_again = True
                if total is not None:
                    rows = _fetch_page(client, url, params_at(offset), page, offset, total)
                else:
                    rows = _confirm_last_page(client, url, params_at, cache, offset, rows, site)
            pages.append(page)
            progress.update(rows)
            received += rows
            if rows < config.page_size:
                break
            offset += config.page_size
    if total is not None and received < total:  # pragma: no cover - _fetch_page sees to it
        raise LaneintentError(f"{site}: the portal download is incomplete: {received} of "
                              f"{total} rows")
    log.info("%s: %d portal rows in %d pages (%s)", site, received, len(pages),
             "as many as the row count" if total is not None
             else "no row count; the end was confirmed by reading it again")
    return pages


def _page_rows(path: Path, page_size: int, page: Path) -> int:
    """Data rows of a page file (``path``, named ``page`` in messages), once it is whole.

    Raises
    ------
    _BadAnswer
        Empty, ending inside a line (a connection cut mid-row), or not a readable portal CSV.
    DataError
        More rows than the page size (the server ignores ``$limit``: fetching again is futile).
    """
    data = path.read_bytes()
    if not data.strip():
        raise _BadAnswer(f"{page.name}: empty answer, not even a header line")
    if not data.endswith(b"\n"):
        # SODA ends every CSV line, the last one too, with a line end.
        raise _BadAnswer(f"{page.name}: the answer ends inside a line (connection cut?)")
    try:
        rows = len(read_portal_csv(page, data=data))
    except DataError as exc:
        if not exc.detail.startswith("empty file: no data rows"):  # an empty page is fine
            raise _BadAnswer(f"unreadable page: {exc}") from None
        rows = 0
    if rows > page_size:
        raise DataError(f"page has {rows} rows, more than the page size {page_size}",
                        path=page)
    return rows


def _fetch_page(client: PortalClient, url: str, params: dict[str, str], page: Path,
                offset: int, total: int | None) -> int:
    """Make sure ``page`` holds its complete page; return its number of rows.

    A page shorter than the page size ends the download, so a page cut short without the
    connection reporting it (no Content-Length, a proxy) would silently lose rows. With the
    row count known, a short page that is not the last one is fetched again (without it,
    :func:`_confirm_last_page` decides). A cached page that is not whole (cut by a run from
    before pages were checked, a disk problem) is discarded and fetched again.
    """
    config = client.config
    checked: list[int] = []

    def validate(path: Path) -> None:
        checked.append(_page_rows(path, config.page_size, page))

    expected = config.page_size if total is None else min(config.page_size,
                                                            max(total - offset, 0))
    rows = 0
    for attempt in range(config.max_retries + 1):
        if page.exists():
            try:
                rows = _page_rows(page, config.page_size, page)
            except _BadAnswer as exc:
                log.info("%s: cached page is not whole (%s); fetching it again", page, exc)
                page.unlink()
        if not page.exists():
            client.download(url, params, page, validate)
            rows = checked[-1]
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


def _confirm_last_page(client: PortalClient, url: str,
                       params_at: Callable[[int], dict[str, str]], cache: Path, offset: int,
                       rows: int, site: str) -> int:
    """Without a row count, show that the short page at ``offset`` is the whole last page.

    A connection closed early at a line end looks exactly like a short last page. Evidence of
    the end: the page after it is empty, and a second read of this page gives as many rows
    (a cut only loses rows, so the page file keeps the fullest read, and the end is shown when
    the most rows were read twice). A page after it that is not empty means this one lost
    rows; it is read again until it is full. Returns the rows of the page (the page size
    when it turned out full: the download goes on).

    Raises
    ------
    LaneintentError
        No such evidence within ``max_retries`` further reads.
    """
    config = client.config
    page = cache / f"page-{offset}.csv"
    after = offset + config.page_size
    after_rows: int | None = None
    counts = [rows]
    for attempt in range(config.max_retries + 2):
        best = max(counts)
        if best == config.page_size:
            return best
        if best > 0 and after_rows is None:
            after_rows = _fetch_page(client, url, params_at(after), cache / f"page-{after}.csv",
                                     after, None)
            if after_rows:
                log.info("%s: %d rows, but the page after it has rows: it lost some; fetching "
                         "it again", page, best)
        if (best == 0 or after_rows == 0) and counts.count(best) >= 2:
            return best
        if attempt == config.max_retries + 1:
            break
        if len(counts) > 1:  # two reads disagreed: give the connection a moment
            client.sleep(config.backoff_s * 2 ** (len(counts) - 2))
        counts.append(_read_again(client, url, params_at(offset), page, best))
    raise LaneintentError(
        f"cannot show that the {site} portal download is complete: the portal gave no row "
        f"count, and the page at offset {offset} came back with {counts} rows"
        + (" while the page after it has rows" if after_rows else "")
        + " (the end needs a short page read twice alike and an empty page after it)")


def _read_again(client: PortalClient, url: str, params: dict[str, str], page: Path,
                best: int) -> int:
    """Fetch ``page`` once more; keep the new read in its place if it has more rows."""
    config = client.config
    fresh = page.with_name(f"recheck-{page.name}")
    checked: list[int] = []

    def validate(path: Path) -> None:
        checked.append(_page_rows(path, config.page_size, page))

    try:
        client.download(url, params, fresh, validate)
        rows = checked[-1]
        if rows > best:
            os.replace(fresh, page)
        return rows
    finally:
        fresh.unlink(missing_ok=True)


def _row_count(client: PortalClient, url: str, where: str) -> int | None:
    """How many rows the query has; None if the server will not say (after retries)."""
    try:
        text = client.get_text(url, {"$select": "count(*)", "$where": where},
                               validate=_parse_count)
    except LaneintentError as exc:
        if str(exc).startswith("cannot reach"):
            raise
        log.info("row count unavailable: %s", exc)
        return None
    return _parse_count(text)


def _parse_count(text: str) -> int:
    """The number in a SODA ``count(*)`` answer (``"count"\\n"1,234"\\n``).

    Raises :class:`_BadAnswer` for an answer cut short (a value without its closing quote or
    line end could be missing digits) or without a number.
    """
    lines = text.split("\n")
    value = lines[1].strip() if len(lines) > 1 else ""
    if value.startswith('"'):
        if len(value) < 2 or not value.endswith('"'):
            raise _BadAnswer("the row count answer is cut short")
        value = value[1:-1]
    elif len(lines) < 3:
        raise _BadAnswer("the row count answer is cut short (no line end)")
    digits = value.replace(",", "")
    if not digits.isdigit() or any(line.strip() for line in lines[2:]):
        raise _BadAnswer(f"the row count answer is not a number: {text[:60]!r}")
    return int(digits)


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
        One per 15-minute period, in :data:`~laneintent.data.sites.RECORDINGS` order, with
        ``repairs["duplicate_rows_dropped"]``.
    """
    pages = fetch_pages(site, config, client)
    raw = _concat_pages([_numeric_page(read_portal_csv(page), page) for page in pages])
    source = Path(config.cache_dir) / site
    yield from _split_periods(raw, site, source)


def _numeric_page(raw: pd.DataFrame, path: Path) -> pd.DataFrame:
    """Parse a page's numbers right away: many pages of strings would not fit in memory."""
    out = pd.DataFrame(parse_columns(raw, NGSIM_COLUMNS, path=path))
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
    CSV exports (rows of other locations are dropped by their ``location`` column and counted,
    ``other_location_rows_dropped`` on the first recording made from the export; a CSV without
    one is used when its name mentions the site). Text files win over zip members, and both
    over portal rows, when they hold the same recording.

    Files named otherwise, as the user's explicit choice: ``path`` itself a ``.txt`` of any
    name, or the only ``.txt`` member of a zip that holds no ``trajectories-<period>.txt`` of
    ``site``, is read as the recording its name mentions (e.g. ``...0805am-0820am...``; I-80's
    ``0400pm-0415pm`` spelling too) or else as the site's *first* recording (``us101``:
    ``0750am-0805am``, ``i80``: ``0400-0415``), and the log says which (``log.info``). Not when
    the name points at the other site (``trajectories-<its period>``, ``i-80``/``i80``,
    ``us-101``/``us101``).

    Yields
    ------
    Recording
        In :data:`~laneintent.data.sites.RECORDINGS` order, for each period found.

    Raises
    ------
    DataError
        ``path`` does not exist or holds nothing for ``site``; any bad input in the files,
        including a CSV that is empty, lacks its header line or uses another separator than
        ``,`` (and, given directly as ``path``, a CSV that is no portal export).
    """
    path = Path(path)
    if not path.exists():
        raise DataError("download.path does not exist", path=path)
    given = path.is_file()
    candidates = [path] if given else sorted(p for p in path.rglob("*") if p.is_file())
    texts: dict[str, _TextFile] = {}
    zipped: dict[str, _TextFile] = {}
    csvs: list[Path] = []
    for candidate in candidates:
        suffix = candidate.suffix.lower()
        match = _TRAJECTORY_NAME.search(candidate.name)
        if suffix == ".txt" and match and match.group(1) in RECORDINGS[site]:
            texts.setdefault(match.group(1), _TextFile(
                str(candidate), lambda c=candidate: read_ngsim_text(c)))
        elif suffix == ".txt" and given:
            recording = _recording_named(candidate.name, site)
            if recording is None:
                log.info("%s: the name points at another site than %s; not read for %s",
                         candidate, site, site)
            else:
                log.info("%s: a single file given as download.path, read as %s recording %s",
                         candidate, site, recording)
                texts[recording] = _TextFile(str(candidate),
                                             lambda c=candidate: read_ngsim_text(c))
        elif suffix == ".zip":
            try:
                with zipfile.ZipFile(candidate) as archive:
                    _zip_recordings(archive, candidate, site, zipped)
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
    portal = _portal_rows(csvs, site, given) if len(found) < len(RECORDINGS[site]) else None
    if not found and portal is None:
        expected = ", ".join(f"trajectories-{r}.txt" for r in RECORDINGS[site])
        raise DataError(f"nothing for {site} here: expected {expected}, {SITE_ZIPS[site]} or a "
                        f"portal CSV with location '{NGSIM_LOCATION[site]}'", path=path)
    from_portal: dict[str, Recording] = {}
    if portal is not None:
        rows, source, dropped = portal
        from_portal = {rec.recording: rec for rec in _split_periods(rows, site, source)
                       if rec.recording not in found}
        if dropped and from_portal:
            # Counted once, on the first recording the export gives.
            first = next(r for r in RECORDINGS[site] if r in from_portal)
            rec = from_portal[first]
            from_portal[first] = replace(rec, repairs={
                **rec.repairs, "other_location_rows_dropped": dropped})
    lanes = ngsim_geometry(site).lane_ids
    for recording in RECORDINGS[site]:
        if recording in found:
            text = found[recording]
            log.info("%s/%s: reading %s", site, recording, text.name)
            table, repairs = normalise(text.read(), site=site, recording=recording,
                                       path=text.name, valid_lanes=lanes)
            rows_read = (table.num_rows + repairs["duplicate_rows_dropped"]
                         + repairs.get("single_row_tracks_dropped", 0))
            yield Recording(site=site, recording=recording, table=table, repairs=repairs,
                            figures={"source_rows": rows_read})
        elif recording in from_portal:
            yield from_portal[recording]
        else:
            log.warning("%s: no data for recording %s in %s", site, recording, path)


def _site_tokens(site: str) -> tuple[str, ...]:
    """How a file name may mention ``site``, compared without ``-``, ``_`` and spaces."""
    city = SITE_ZIPS[site].lower().split("-")[-2]  # losangeles, emeryville
    return (site, NGSIM_LOCATION[site].replace("-", ""), city)


def _mentions(name: str, site: str) -> bool:
    squashed = re.sub(r"[-_ .]", "", name.lower())
    return any(token in squashed for token in _site_tokens(site))


def _recording_named(name: str, site: str) -> str | None:
    """The recording a file of any name becomes for ``site``; None if it names another site.

    The recording whose period the name mentions (``am``/``pm`` optional), else the first.
    """
    others = [s for s in SITES if s != site]
    match = _TRAJECTORY_NAME.search(name.rsplit("/", 1)[-1].rsplit(":", 1)[-1])
    if match and any(match.group(1) in RECORDINGS[other] for other in others):
        return None
    if any(_mentions(name, other) for other in others) and not _mentions(name, site):
        return None
    plain = re.sub(r"(\d{4})[ap]m", r"\1", name.lower())
    for recording in RECORDINGS[site]:
        if re.sub(r"(\d{4})[ap]m", r"\1", recording) in plain:
            return recording
    return RECORDINGS[site][0]


def _zip_recordings(archive: zipfile.ZipFile, outer: Path, site: str,
                    found: dict[str, _TextFile]) -> None:
    """Register the recordings of ``site`` in a zip; earlier zips win (``found`` is shared).

    ``trajectories-<period>.txt`` members first; when there are none, the zip's only ``.txt``
    member for ``site`` (see :func:`read_local`).
    """
    here: dict[str, _TextFile] = {}
    loose: list[str] = []
    _zip_members(archive, str(outer), site, here, outer, loose)
    if not here:
        # What the user would call the member: the zip's own name and the path inside.
        inside = {display: outer.name + display[len(str(outer)):] for display in loose}
        ours = [display for display in loose if _recording_named(inside[display], site)]
        if len(ours) == 1:
            display = ours[0]
            recording = _recording_named(inside[display], site)
            assert recording is not None
            name, member = display.rsplit(":", 1)
            log.info("%s: the only .txt member, read as %s recording %s", display, site,
                     recording)
            here[recording] = _TextFile(display, _zip_reader(outer, name, member, display))
        elif ours:
            log.info("%s: %d .txt members, none named trajectories-<period>.txt; cannot tell "
                     "which to read: %s", outer, len(ours), ", ".join(ours))
    for recording, text in here.items():
        found.setdefault(recording, text)


def _zip_members(archive: zipfile.ZipFile, name: str, site: str,
                 found: dict[str, _TextFile], outer: Path, loose: list[str],
                 depth: int = 0) -> None:
    """Register ``trajectories-*.txt`` members of ``site`` (also inside nested zips).

    Other ``.txt`` members go to ``loose`` (as ``"<name>:<member>"``), except those named for
    another site's recording and macOS resource forks.
    """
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
                    _zip_members(nested, f"{name}:{member}", site, found, outer, loose,
                                 depth + 1)
            except zipfile.BadZipFile:
                raise DataError("not a readable zip file", path=f"{name}:{member}") from None
        elif (base.lower().endswith(".txt") and not base.startswith("._")
              and not member.startswith("__MACOSX/")
              and not (match and any(match.group(1) in periods
                                     for periods in RECORDINGS.values()))):
            loose.append(f"{name}:{member}")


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


def _portal_rows(csvs: list[Path], site: str,
                 given: bool = False) -> tuple[pd.DataFrame, str, int] | None:
    """This site's rows of all portal CSV files, numbers parsed, and the rows of other
    locations dropped from them; None if there are none."""
    frames = []
    names = []
    dropped = 0
    tokens = {site, NGSIM_LOCATION[site], NGSIM_LOCATION[site].replace("-", "")}
    for csv in csvs:
        if not _is_portal_csv(csv, given):
            continue
        raw = read_portal_csv(csv)
        other = 0
        if "location" in raw.columns:
            location = raw["location"].astype(str).str.strip().str.lower()
            mine = (location == NGSIM_LOCATION[site]).to_numpy()
            other = int((~mine).sum())
            if other:
                per_location = Counter(location[~mine].tolist())
                log.info("%s: %d rows of other locations dropped for %s (%s)", csv, other,
                         site, ", ".join(f"{loc or '(empty)'}: {n}"
                                         for loc, n in sorted(per_location.items())))
            raw = raw.loc[mine].reset_index(drop=True)
        elif not any(token in csv.name.lower() for token in tokens):
            log.info("%s: no location column and the name does not mention %s; skipped",
                     csv, site)
            continue
        if raw.empty:
            continue
        dropped += other
        frames.append(_numeric_page(raw, csv))
        names.append(str(csv))
    if not frames:
        return None
    source = names[0] if len(names) == 1 else ", ".join(names)
    return _concat_pages(frames), source, dropped


def _is_portal_csv(path: Path, given: bool) -> bool:
    """Whether the header names the NGSIM key columns (other CSVs in the folder are skipped).

    Raises
    ------
    DataError
        The file is empty, its first line is data (no header) or its separator is not ``,``;
        or, ``given`` as ``download.path``, it is no portal export.
    """
    with open(path, "rb") as handle:
        header = handle.readline(100_000).decode("utf-8-sig", errors="replace")
        rest = handle.read(1 << 16)
    if not header.strip():
        what = "empty file: no header and no data rows" if not rest.strip() else (
            "line 1 is blank: expected the portal column names (vehicle_id, frame_id, ...)")
        raise DataError(what, path=path, row=1)
    # In a folder, a first line of numbers is NGSIM data only with (at least) its 18 fields.
    problem = csv_header_problem(header, data_fields=1 if given else len(NGSIM_COLUMNS))
    if problem is not None:
        raise DataError(problem, path=path, row=1)
    names = {name.strip().strip('"').strip().lower() for name in header.split(",")}
    if {"vehicle_id", "frame_id"} <= names:
        return True
    if given:
        raise DataError("not an NGSIM portal export: the header has no vehicle_id and "
                        "frame_id columns", path=path, row=1)
    log.info("%s: not an NGSIM portal export (no vehicle_id, frame_id); skipped", path)
    return False
