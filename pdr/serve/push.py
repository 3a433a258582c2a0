"""One Sensor Logger HTTP push message: parsed and checked, or refused with a one-line reason.

The app (Settings → Data streaming → HTTP push) posts, every batch period, one JSON object::

    {"messageId": 12, "sessionId": "...", "deviceId": "...",
     "payload": [{"name": "accelerometer", "time": 1698501144401773000, "values": {"x": .., "y": .., "z": ..}}, ...]}

``time`` is UTC nanoseconds since the epoch; ``name`` the export's base name in lower case. The
three-axis sensors are those of the file reader's table (:data:`pdr.io.sensorlogger.SENSORS`: the
same names, streams, frames and units); other names (orientation, location, battery, ...) are
ignored and counted. The values are checked where they enter: finite, within the physical range
of their kind (:data:`pdr.heading_step.SAMPLE_LIMITS`, the provider's own bounds, which ``pdr stream``
applies too), a time in
the plausible range. The platform's conversion (iOS signs and g) is the session's
(:mod:`pdr.serve.session`), as it is decided once per phone.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from pdr.heading_step import SAMPLE_LIMITS
from pdr.io.sensorlogger import SENSORS_BY_NAME
from pdr.trace import ACC, ACC_UNCAL, GRAVITY, GYRO, GYRO_UNCAL, LINEAR_ACC, MAG, MAG_UNCAL

__all__ = ["PushError", "PushMessage", "parse_push", "MAX_SAMPLES_PER_MESSAGE", "MAX_ID_CHARS", "LIMIT_OF_STREAM"]

#: Most payload entries one message may hold (a 5 s batch of three sensors at 500 Hz is 7500).
MAX_SAMPLES_PER_MESSAGE = 10_000
#: Longest ``sessionId`` / ``deviceId`` accepted, characters.
MAX_ID_CHARS = 128
#: Plausible sample times, UTC ns since the epoch: 2001-09-09 .. 2286-11-20 (a time in s or ms is refused).
_T_MIN_NS, _T_MAX_NS = 10**18, 10**19
_ACC_MAX, _GYRO_MAX, _MAG_MAX, _MAG_UNCAL_MAX = SAMPLE_LIMITS  # the provider's order: acc, gyro, mag, mag_uncal
#: The physical bound of each stream, in its unit (the provider's SAMPLE_LIMITS by kind).
LIMIT_OF_STREAM = {ACC: _ACC_MAX, LINEAR_ACC: _ACC_MAX, GRAVITY: _ACC_MAX, ACC_UNCAL: _ACC_MAX,
                   GYRO: _GYRO_MAX, GYRO_UNCAL: _GYRO_MAX, MAG: _MAG_MAX, MAG_UNCAL: _MAG_UNCAL_MAX}
_NUM = (int, float)  # exact types: bool is refused


class PushError(ValueError):
    """A message refused: its one-line reason (HTTP 400)."""


@dataclass
class PushMessage:
    """A checked push message.

    Attributes
    ----------
    message_id : int
    session_id, device_id : str
    samples : dict
        Per sensor push name (a :data:`pdr.io.sensorlogger.SENSORS` name), ``(t_s (n,), values (n, 3))``
        as the app sent them (its frame and units), in payload order; ``t_s`` is ``time / 1e9``, as the
        file reader's clock.
    ignored : int
        Payload entries of other sensors (not used).
    names_ignored : set of str
        Their names (the first few).
    """

    message_id: int
    session_id: str
    device_id: str
    samples: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    ignored: int = 0
    names_ignored: set[str] = field(default_factory=set)

    @property
    def n_samples(self) -> int:
        """Samples of the known sensors."""
        return sum(len(t) for t, _ in self.samples.values())

    def time_span_s(self) -> tuple[float, float] | None:
        """The first and last sample time, s (None without samples)."""
        ts = [t for t, _ in self.samples.values() if len(t)]
        if not ts:
            return None
        return min(float(t.min()) for t in ts), max(float(t.max()) for t in ts)


def _kind(v: object) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, (int, float)):
        return f"the number {v!r}"
    if isinstance(v, str):
        return f"the string {v[:30]!r}" if len(v) <= 30 else f"a string of {len(v)} characters"
    return {dict: "an object", list: "an array"}.get(type(v), type(v).__name__)


def _text_id(d: dict, key: str) -> str:
    v = d.get(key)
    if not isinstance(v, str) or not v or len(v) > MAX_ID_CHARS or not v.isprintable():
        raise PushError(f"{key!r}: expected a printable string of 1..{MAX_ID_CHARS} characters, found {_kind(v)}")
    return v


def _decode(body: bytes) -> dict:
    try:
        d = json.loads(body)
    except RecursionError:
        raise PushError("expected a JSON object, found JSON nested too deep") from None
    except (ValueError, UnicodeDecodeError) as e:
        raise PushError(f"expected a JSON object, found text that is not JSON ({getattr(e, 'msg', e)})") from None
    if not isinstance(d, dict):
        raise PushError(f"expected a JSON object {{messageId, sessionId, deviceId, payload}}, found {_kind(d)}")
    return d


def parse_push(body: bytes, max_samples: int = MAX_SAMPLES_PER_MESSAGE) -> PushMessage:
    """A push message from the request's body.

    Raises
    ------
    PushError
        Not JSON, a missing or mistyped key, more than ``max_samples`` payload entries, a
        non-finite value or one beyond the physical range of its sensor, an implausible time; the
        message says which entry and what was expected.
    """
    d = _decode(body)
    mid = d.get("messageId")
    if type(mid) is not int or mid < 0:
        raise PushError(f"'messageId': expected a whole number >= 0, found {_kind(mid)}")
    msg = PushMessage(mid, _text_id(d, "sessionId"), _text_id(d, "deviceId"))
    payload = d.get("payload")
    if not isinstance(payload, list):
        raise PushError(f"'payload': expected an array of samples, found {_kind(payload)}")
    if len(payload) > max_samples:
        raise PushError(f"'payload': expected at most {max_samples} samples in one message, found {len(payload)}")
    rows: dict[str, list[tuple[float, float, float, float]]] = {}
    for i, e in enumerate(payload):
        if not isinstance(e, dict):
            raise PushError(f"payload[{i}]: expected an object {{name, time, values}}, found {_kind(e)}")
        name = e.get("name")
        if not isinstance(name, str):
            raise PushError(f"payload[{i}].name: expected a string, found {_kind(name)}")
        sensor = SENSORS_BY_NAME.get(name)
        if sensor is None:
            msg.ignored += 1
            if len(msg.names_ignored) < 8:
                msg.names_ignored.add(name[:40])
            continue
        rows.setdefault(name, []).append(_sample(e, i, name, LIMIT_OF_STREAM[sensor.stream]))
    for name, r in rows.items():
        a = np.array(r, dtype=np.float64)
        msg.samples[name] = (a[:, 0] / 1e9, a[:, 1:])
    return msg


def _sample(e: dict, i: int, name: str, limit: float) -> tuple[float, float, float, float]:
    """One payload entry of a three-axis sensor: (time ns, x, y, z), checked."""
    t = e.get("time")
    if type(t) not in _NUM:
        raise PushError(f"payload[{i}] ({name}).time: expected UTC nanoseconds since the epoch, found {_kind(t)}")
    if not (_T_MIN_NS <= t < _T_MAX_NS):
        raise PushError(f"payload[{i}] ({name}).time: expected UTC nanoseconds since the epoch "
                        f"({_T_MIN_NS:.0e}..{_T_MAX_NS:.0e}), found {t!r}")
    v = e.get("values")
    if not isinstance(v, dict):
        raise PushError(f"payload[{i}] ({name}).values: expected an object {{x, y, z}}, found {_kind(v)}")
    xyz = []
    for k in ("x", "y", "z"):
        c = v.get(k)
        if type(c) not in _NUM:
            raise PushError(f"payload[{i}] ({name}).values.{k}: expected a number, found {_kind(c)}")
        try:
            f = float(c)
        except OverflowError:
            f = math.inf
        if not math.isfinite(f):
            raise PushError(f"payload[{i}] ({name}).values.{k}: expected a finite number, found {c!r}")
        xyz.append(f)
    n = math.hypot(*xyz)
    if not n <= limit:
        raise PushError(f"payload[{i}] ({name}): expected |(x, y, z)| <= {limit:g}, found {n:.6g}")
    return float(t), xyz[0], xyz[1], xyz[2]
