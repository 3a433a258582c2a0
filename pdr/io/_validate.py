"""Validation shared by every reader: repair what can be repaired, refuse the rest.

A repair comes with a counted warning; a refusal is a
:class:`~pdr.errors.TraceError` that names the file (and line), what was
expected and what was found.

Per sensor stream (:func:`make_stream`):

- rows with NaN or inf in time or values are dropped (counted);
- isolated corrupt timestamps are dropped, each named by its line (or
  sample) and value: a few samples far from both neighbours (which agree with
  each other) and outside the time span of the rest of the stream (t = 1e20,
  0, or 1e6 s after the rest); a stray line inside the span is sorted
  instead (:func:`pdr.io._clock.clock_outliers`);
- samples out of time order are sorted (stable; counted); a clock that goes
  back and stays back over a stretch of samples (a restart, two recordings
  run together) is refused (:func:`pdr.io._clock.repair_clock`);
- samples with a timestamp equal to the previous one are dropped, the
  first kept (counted);
- gaps longer than 5 median sample intervals are reported (count, longest);
- an empty stream is left out (the reader decides whether that is an error).

Over the trace (:func:`finish`): at least one stream with samples, and unit
sanity (:func:`check_units`): a magnetometer whose median field strength is
about 1000x or 0.01x the plausible 20-70 µT "looks like nT" / "looks like
gauss"; an accelerometer with median ``|a|`` about 1 "looks like g"; a
gyroscope whose median rate is tens of units "looks like deg/s". The
magnetometer is judged on its plausible samples only: a sensor glitch
(:func:`magnetometer_glitches`: ``|m|`` beyond ``MAG_MAX_UT``, or a start-up
stretch ``MAG_GLITCH_FACTOR`` times off the stream's median) is masked by
:func:`finish` with one warning per stream saying where and why, and refused
only when it leaves too little (under 10 %) of the stream.
"""

from __future__ import annotations

import zipfile
import zlib
from collections.abc import Mapping

from pdr.io._clock import MAX_BACK_JUMP_S, clock_outliers
from pdr.io._ranges import MAX_TIME_S, MAX_TRUTH_XY_M, MAX_VALUE, START_YEARS, check_ranges
from pdr.io._stream import GAP_FACTOR, Report, make_stream, subset_stream
from pdr.io._units import (
    check_units,
    check_units_and_glitches,
    glitch_warning,
    gyro_field_scale,
    gyro_field_scale_unmasked,
    magnetometer_glitches,
)
from pdr.trace import (
    GroundTruth,
    SensorStream,
    Trace,
    TraceMetadata,
)

__all__ = [
    "ZIP_ERRORS",
    "Report",
    "make_stream",
    "clock_outliers",
    "MAX_BACK_JUMP_S",
    "check_units",
    "finish",
    "gyro_field_scale",
    "magnetometer_glitches",
    "GAP_FACTOR",
    "check_ranges",
    "MAX_TIME_S",
    "MAX_VALUE",
    "MAX_TRUTH_XY_M",
    "START_YEARS",
]


#: What a damaged zip archive can raise from :mod:`zipfile` (beyond BadZipFile: an unsupported
#: version or compression, an "encrypted" flag, a truncated member, a broken deflate stream).
ZIP_ERRORS = (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError, OSError, ValueError)

#: The old private name of :func:`pdr.io._units.gyro_field_scale_unmasked` (the tests use it).
_gyro_field_scale = gyro_field_scale_unmasked


def finish(
    sensors: Mapping[str, SensorStream | None],
    metadata: TraceMetadata,
    truth: GroundTruth | None,
    rep: Report,
    check: bool = True,
) -> Trace:
    """Assemble the Trace: drop empty streams, require samples, check units, mask magnetometer glitches.

    A magnetometer glitch (:func:`magnetometer_glitches`) is dropped from its
    stream with one warning that names the stream, where the glitch is
    (seconds from the trace's first sample, sample count) and why.

    Raises
    ------
    TraceError
        No stream holds a sample, or a unit check fails (:func:`check_units`).
    """
    clean = {k: s for k, s in sensors.items() if s is not None and len(s) > 0}
    if not clean:
        raise rep.error("expected sensor samples, found none")
    clean, metadata, truth = check_ranges(clean, metadata, truth, rep)
    if check:
        glitches = check_units_and_glitches(clean, rep)
        if glitches:
            t0 = min(float(s.t_s[0]) for s in clean.values())
            for name, (g, level) in glitches.items():
                rep.warn(glitch_warning(clean[name], g, level, t0))
                clean[name] = subset_stream(clean[name], ~g)
    return Trace(clean, metadata=metadata, truth=truth, warnings=tuple(rep.warnings))
