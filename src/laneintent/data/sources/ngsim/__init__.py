"""Real NGSIM trajectories: the US DOT data portal (``ngsim``) and files a user has (``local``).

:func:`download_portal` pages dataset ``8ect-6jqj`` out of the portal's SODA API into a cache
of checked pages and succeeds only with evidence that no row is missing
(:mod:`~laneintent.data.sources.ngsim.portal`, requests retried by
:mod:`~laneintent.data.sources.ngsim.client`). :func:`read_local` reads the original
``trajectories-<period>.txt`` files, the per-site zips and portal CSV exports
(:mod:`~laneintent.data.sources.ngsim.local`, :mod:`~laneintent.data.sources.ngsim.zips`,
:mod:`~laneintent.data.sources.ngsim.names`).

Both sources then go through :mod:`laneintent.data.sources.ngsim_format`: portal rows are split
into the three 15-minute periods by ``global_time - 100 ms * frame_id``
(:mod:`~laneintent.data.sources.ngsim.periods`), each period is de-duplicated and normalised.
"""

from laneintent.data.sources.ngsim.client import MAX_RETRY_AFTER_S, PortalClient
from laneintent.data.sources.ngsim.local import read_local
from laneintent.data.sources.ngsim.names import SITE_ZIPS
from laneintent.data.sources.ngsim.periods import FRAME_MS, KNOWN_PERIOD_STARTS, PERIOD_GAP_MS
from laneintent.data.sources.ngsim.portal import download_portal, fetch_pages, resource_url

__all__ = [
    "FRAME_MS",
    "KNOWN_PERIOD_STARTS",
    "MAX_RETRY_AFTER_S",
    "PERIOD_GAP_MS",
    "SITE_ZIPS",
    "PortalClient",
    "download_portal",
    "fetch_pages",
    "read_local",
    "resource_url",
]
