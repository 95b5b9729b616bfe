"""highD recordings as canonical trajectory tables (``download.source = highd``).

highD (German highways, drone video at 25 Hz, 60 recordings at 6 locations) comes as three CSV
files per recording ``XX``: ``XX_tracks.csv``, ``XX_tracksMeta.csv``, ``XX_recordingMeta.csv``
(:mod:`~laneintent.data.sources.highd.files`). :func:`read_highd` turns the selected recordings
into :class:`~laneintent.data.sources.Recording` objects of the site ``highd``
(:data:`~laneintent.data.sites.HIGHD_SITE`); :mod:`~laneintent.data.sources.highd.writer`
writes the same files from a simulated scene, for tests and fixtures.

Conventions
-----------
Sections
    Each highD recording has two carriageways; each becomes its own canonical recording,
    ``XX_upper`` (``drivingDirection`` 1, the upper lanes of the image, driving towards -x) and
    ``XX_lower`` (``drivingDirection`` 2, towards +x), with its own geometry
    (``Recording.geometry``; ``download`` writes it as ``<recording>.geometry.json`` beside the
    trajectories, :func:`~laneintent.data.sites.recording_geometry_path`). Vehicle ids are
    highD's (unique within a recording).
Coordinates
    highD's ``x``, ``y`` are the upper-left corner of the bounding box in the image frame
    (metres, ``y`` growing downwards), ``width`` its extent along x (the vehicle's length) and
    ``height`` along y (its width). The canonical ``local_y`` is the front bumper along the
    driving direction: ``x + width`` on the lower carriageway; on the upper one the road is
    mirrored, ``local_y = road_end - x`` with ``road_end`` the largest ``x + width`` of any
    vehicle in the recording, so that every vehicle moves towards +``local_y``. ``local_x`` is
    the lateral centre (``y + height / 2``) measured from the left road edge in the driving
    direction, the marking next to the median, towards the right: ``y_c - lower[0]`` on the
    lower carriageway, ``upper[-1] - y_c`` on the upper one (``upper`` / ``lower``: the
    ``upperLaneMarkings`` / ``lowerLaneMarkings``, ``;``-separated y values).
Lanes
    Canonical lane 1 is the leftmost in the driving direction (next to the median), as in
    NGSIM; lane ``k`` lies between borders ``k - 1`` and ``k`` of the markings so measured
    (:func:`~laneintent.data.sources.highd.convert.canonical_borders`). highD's ``laneId``
    counts the regions between all markings from the top of the image (1 above the first
    upper marking): upper lanes ``2 .. len(upper)`` map to canonical ``len(upper) + 1 - laneId``,
    lower lanes ``len(upper) + 2 ..`` to ``laneId - len(upper) - 1``. A ``laneId`` that is not
    a lane of the vehicle's carriageway is an error. The geometry's lanes are present along the
    whole section (``local_y`` 0 .. the section's largest ``local_y``, the geometry's
    ``length``); there are no interim lanes.
Time
    highD frame ``f`` is at ``f / frameRate`` s; canonical frame ``k`` at ``k / 10`` s. Each
    track is resampled to the 10 Hz instants within its first and last frame: positions, speed
    and acceleration linearly interpolated; lane, preceding and following id taken from the last
    highD frame at or before the instant. ``global_time`` is ``100 k`` ms (milliseconds since
    the recording's frame 0: highD gives no date). Tracks seen at fewer than two instants are
    left out.
Values
    ``speed`` = ``xVelocity`` and ``acceleration`` = ``xAcceleration`` along the driving
    direction (sign flipped on the upper carriageway); ``length`` / ``width`` are tracksMeta's
    ``width`` / ``height``; ``class`` ``Car`` / ``Truck`` -> ``v_class`` 2 / 3. ``preceding`` /
    ``following`` are highD's ids, 0 when none or when that vehicle has no row at the same
    10 Hz frame or is no longer ahead (behind) there; ``space_headway`` is the front-to-front
    distance to the preceding vehicle, ``time_headway`` that over the speed (9999.99 s when
    stopped), both 0 without one. A speed slightly against the driving direction (down to
    -0.5 m/s, a standing vehicle's noise) becomes 0, counted as ``negative_speeds_clipped``.

The rows are built as NGSIM rows (feet) and go through the one NGSIM normaliser, so the
canonical tables of all sources pass the same checks.

Errors
------
As for NGSIM, a one-line :class:`~laneintent.errors.DataError` naming the file, line (header =
line 1) and column: missing files of a recording, missing or unknown columns, bad cells,
inconsistent frame rates, tracks whose frames repeat or jump, ids of ``XX_tracks.csv`` not in
``XX_tracksMeta.csv`` (and the reverse), first/last frame or frame counts that disagree,
unknown classes, driving directions and lanes. Every selected recording's files are found
before any is converted; nothing is written by this package.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Literal

from laneintent.data.sources import Recording
from laneintent.data.sources.highd.convert import convert_recording, recording_name
from laneintent.data.sources.highd.files import available_recordings, recording_files

__all__ = ["convert_recording", "read_highd", "recording_name", "selected_recordings"]


def selected_recordings(directory: str | Path,
                        recordings: Sequence[int] | Literal["all"]) -> list[int]:
    """The recording ids to read: ``recordings`` as given, or every one in ``directory``.

    Raises a DataError for the first selected recording that misses a file.
    """
    directory = Path(directory)
    ids = available_recordings(directory) if recordings == "all" else list(recordings)
    if recordings != "all" and not directory.is_dir():
        available_recordings(directory)  # the one-line "not a directory" error
    for recording_id in ids:
        recording_files(directory, recording_id)
    return ids


def read_highd(directory: str | Path,
               recordings: Sequence[int] | Literal["all"] = "all") -> Iterator[Recording]:
    """The canonical recordings of the selected highD recordings, in id order.

    Parameters
    ----------
    directory
        Holds ``XX_tracks.csv``, ``XX_tracksMeta.csv``, ``XX_recordingMeta.csv``.
    recordings
        highD recording ids (``[1, 2]``) or ``"all"`` in ``directory``.

    Yields
    ------
    Recording
        ``XX_upper`` then ``XX_lower`` per recording (a carriageway without vehicles is
        skipped), each with ``geometry`` set and ``figures`` naming the highD recording,
        location and frame rate.
    """
    directory = Path(directory)
    for recording_id in selected_recordings(directory, recordings):
        yield from convert_recording(directory, recording_id)
