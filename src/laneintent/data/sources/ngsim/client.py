"""HTTP for the US DOT portal: GET with retries, streaming answers to files atomically.

429 (honouring ``Retry-After``) and 5xx answers, dropped connections and connections cut
mid-answer are retried with exponential backoff; an answer that arrived but fails its caller's
check (:class:`BadAnswer`) is fetched again the same way. A server that cannot be reached at all
(offline, DNS failure) is one clear error at the first request.
"""

from __future__ import annotations

import email.utils
import logging
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import requests
import urllib3.exceptions

from laneintent.artifacts import atomic_path
from laneintent.config import PortalConfig
from laneintent.errors import LaneintentError

log = logging.getLogger(__name__)

MAX_RETRY_AFTER_S = 600.0
"""Longest wait a server's ``Retry-After`` can impose."""

_RETRY_STATUSES = frozenset({429, 500, 502, 503, 504})
_CHUNK_BYTES = 1 << 16


class Retryable(Exception):
    """A failed attempt worth repeating (HTTP 429/5xx, dropped or cut connection)."""

    def __init__(self, reason: str, retry_after: float | None = None) -> None:
        super().__init__(reason)
        self.retry_after = retry_after


class BadAnswer(Retryable):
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

    Not ``urllib3.util.Retry`` (mounted on the session): it retries only until the response
    headers arrive, not a body cut mid-stream or an answer ``validate`` rejects, so this loop
    would stay anyway; and it differs where the tests pin the behaviour (no wait before the
    first retry, ``Retry-After`` uncapped and instead of the backoff, ``time.sleep`` not
    injectable, connection failures retried before anything has answered).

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
        raises :class:`BadAnswer` the attempt failed and is repeated like a cut connection.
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
            raise Retryable(f"HTTP {status}", seconds)
        if status != 200:
            body = " ".join(response.text.split())[:200]
            raise LaneintentError(f"portal answered HTTP {status} for {url}: {body}")

    def _with_retries(self, url: str, attempt: Callable[[], None]) -> None:
        retries = self.config.max_retries
        for number in range(retries + 1):
            try:
                attempt()
                return
            except Retryable as exc:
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

