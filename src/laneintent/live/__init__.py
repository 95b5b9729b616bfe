"""The predictor in a running traffic simulation: ``laneintent live`` and the ``live`` stage.

Modules (each documents its rules):

:mod:`~laneintent.live.scene`
    A SUMO scene stepped in-process (libsumo, or TraCI).
:mod:`~laneintent.live.tracking`
    Scene vehicles → canonical rows per step, as the ``sim`` source makes them (ids, causal
    tracking noise, lane ids, units).
:mod:`~laneintent.live.buffer`
    Per-vehicle ring buffer; windows built from it by the ``preprocess`` code.
:mod:`~laneintent.live.announcer`
    Threshold + k consecutive steps.
:mod:`~laneintent.live.events`
    Announcements matched to lane-border crossings: lead times, false alarms.
:mod:`~laneintent.live.loop`
    The loop, its timings and ``metrics/live.json``; a recorded trajectory replayed.
:mod:`~laneintent.live.plots`, :mod:`~laneintent.live.animation`
    Lead-time histogram; top-view animation and still frame.
:mod:`~laneintent.live.slots`
    Dense per-vehicle array rows for sparse vehicle ids.
"""
