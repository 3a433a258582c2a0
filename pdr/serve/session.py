"""One phone's live session: messages merged in order, its heading provider, its steps and its track.

A :class:`Session` takes checked push messages (:class:`pdr.serve.push.PushMessage`) of one
``(deviceId, sessionId)``:

1. **Order and loss.** Messages are released in ``messageId`` order. One that arrives after a later
   one waits until the missing one comes, or until the held messages reach ``reorder_window_s`` of
   sample time past what was released (or ``max_held_messages``): the missing ids are then a gap
   (counted, ``last_gap``), and the provider predicts through it. A message whose id was already
   released or given up arrives too late: its samples are dropped and counted. A new message whose
   samples lie more than ``reorder_window_s`` before what was released is refused (time going
   backwards: :class:`~pdr.serve.push.PushError`).
2. **The phone's conventions.** The file reader's table (:data:`pdr.io.sensorlogger.SENSORS`): iOS
   signs and g turned into Android's frame and SI units; the accelerometer with gravity from
   ``totalacceleration``, else ``accelerometer`` + ``gravity`` (gravity interpolated onto the
   accelerometer's times), else ``accelerometeruncalibrated``, chosen once; one magnetometer stream
   (``magnetometeruncalibrated`` with a calibration, else ``magnetometer`` when the phone sends it),
   chosen once, as ``pdr track`` reads a recording that holds only that stream.
3. **Heading.** Each sample of a released message, in time order, goes to the session's
   :class:`~pdr.heading.provider.HeadingProvider` (``pdr stream``'s, built by
   :class:`pdr.commands._provider.ProviderRecipe`); the estimates it gives are the served heading.
   Accepted samples (the provider did not drop them as late) go to the recording.
4. **Steps** (:class:`pdr.serve.live_track.LiveTrack`). The motion stage's own detector (:func:`pdr.motion.steps.detect_steps_uniform`) runs
   every ``detect_every_s`` over the last ``step_window_s`` of the accelerometer on the batch's base
   clock (``t0 + k / fs``, ``fs`` the :func:`pdr.signal.robust_rate_hz` of the first
   ``rate_after_s``), with the gyro-aided tilt (:func:`pdr.motion.attitude.gravity_gyro_aided`)
   for its turn-in-place test. A step is committed once it is ``step_margin_s`` before the
   window's end and ``step_left_margin_s`` after its start (where the zero-phase filter and the
   walking runs see what the whole recording would show them); the steps after it are provisional
   (counted and drawn as the walker's position, not in the track). Committed steps still in the
   window are compared with each detection and taken again where it differs (a walking run's
   first step, which the detector judges by the run's median). The cost per detection is bounded
   by the window, not the session's length.
5. **Track.** Each committed step's stride (:func:`pdr.motion.stride.stride_lengths`) and heading
   (the provider's walking direction at the step's middle, as the position stage takes it)
   dead-reckoned (:func:`pdr.position.track.dead_reckon`) from the start.
"""

from __future__ import annotations

import datetime as _dt
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from pdr.heading_step import TIE_RANK
from pdr.io.sensorlogger import SENSORS_BY_NAME, guess_platform, platform_conventions, to_android_scale
from pdr.serve.live_track import LiveTrack
from pdr.serve.push import PushError, PushMessage
from pdr.trace import ACC, GYRO, MAG, MAG_UNCAL

__all__ = ["SessionLimits", "Session"]

_KIND_NAMES = ("acc", "gyro", "mag", "mag_uncal")  # the provider's sample types, by kind (pdr.heading_step.ACC ...)
_STREAM_OF_KIND = (ACC, GYRO, MAG, MAG_UNCAL)


@dataclass(frozen=True)
class SessionLimits:
    """How a session orders, bounds and detects (seconds are sample time unless said).

    Attributes
    ----------
    reorder_window_s : float
        Messages wait this long for a missing one; samples this far behind are refused as time going backwards.
    max_held_messages : int
        Messages held at most while one is missing (then it is a gap).
    max_held_samples : int
        Their samples at most (then too it is a gap): the rate bucket's worth, 64 full messages would be 640,000.
    max_ahead_s : float
        A message with a sample this far past the session's latest (or its own first), plus the wall-clock
        time since that latest came, is refused: a phone pushing live cannot get there without ``pdr
        serve``'s 600 s idle expiry ending the session first, and once released it would make every
        later message "time going backwards".
    max_id_jump : int
        A ``messageId`` this far past the next one expected is refused (1000 s of 0.1 s batches): once
        released it would make every later message late.
    step_window_s, step_margin_s, step_left_margin_s, detect_every_s, rate_after_s : float
        The step detection's tail window, how far a step must be from its end and its start to be
        committed, how often it runs, and the accelerometer time after which the base rate is fixed.
    heading_keep_s : float
        Heading estimates kept (for the steps' middles).
    max_samples_per_s : float
        Samples per wall-clock second a session may send on average (a bucket of ``burst_s`` of them).
    burst_s : float
    warnings_kept : int
        The last warnings shown in the state.
    noted_kept : int
        Warnings remembered as said (said again once forgotten): texts naming message ids or sensor
        names would otherwise grow the set without end.
    """

    reorder_window_s: float = 2.0
    max_held_messages: int = 64
    max_held_samples: int = 15_000
    max_ahead_s: float = 600.0
    max_id_jump: int = 10_000
    step_window_s: float = 30.0
    step_margin_s: float = 5.0
    step_left_margin_s: float = 10.0
    detect_every_s: float = 1.0
    rate_after_s: float = 10.0
    heading_keep_s: float = 40.0
    max_samples_per_s: float = 1500.0
    burst_s: float = 10.0
    warnings_kept: int = 5
    noted_kept: int = 256


class Session:
    """One phone's session (module docstring).

    Parameters
    ----------
    sid : str
        The server's id of the session (URL-safe).
    device_id, session_id : str
        As the phone sends them.
    recipe : ProviderRecipe
        Makes the session's heading provider (``pdr stream``'s construction).
    pipeline : PipelineConfig
        Its ``steps`` (the detector's options) and ``stride_model``.
    profile : StrideProfile or None
        The walker's stride profile (default: the model's population default).
    start_xy_m : (float, float)
        Where the track starts, map metres.
    limits : SessionLimits
    recorder : pdr.serve.record.Recorder or None
        Receives every accepted sample.
    platform : {"android", "ios"} or None
        The phone's platform (None: guessed from its first message as the file reader guesses).
    standardised : bool
        The app's "Standardise Units & Frames" (iOS).
    plan : FloorPlan or None
        With ``match``: the particle filter keeps the walk on it.
    match : MatchConfig or None
        The particle filter's options (``PipelineConfig.match``); each committed step is one step of
        a :class:`pdr.position.particles.ParticleRun`, the track its weighted mean after each step
        (the live, forward estimate: ``pdr track --match`` draws the best final particle's ancestry,
        which only the whole walk gives).
    start_known : bool
        The start was given (``--start``); else the particles spread over the plan's walkable area.
    clock : callable
        Wall-clock seconds (``time.monotonic``), for the rate bucket and the idle time.
    """

    def __init__(self, sid: str, device_id: str, session_id: str, recipe: Any, pipeline: Any, *,
                 profile: Any = None, start_xy_m: tuple[float, float] = (0.0, 0.0),
                 limits: SessionLimits | None = None, recorder: Any = None, platform: str | None = None,
                 standardised: bool = False, plan: Any = None, match: Any = None, start_known: bool = True,
                 clock: Any = time.monotonic) -> None:
        from pdr.motion.stride import StrideProfile

        self.id, self.device_id, self.session_id = sid, device_id, session_id
        self.limits, self.recorder = limits or SessionLimits(), recorder
        self.profile = profile or StrideProfile.default(pipeline.stride_model)
        # the phone's gyro bias as the batch takes it (pipeline.run); the holding offset is the live track's
        self.recipe = recipe.with_profile(self.profile)
        self.start_xy_m = (float(start_xy_m[0]), float(start_xy_m[1]))
        self.platform, self.standardised, self.clock = platform, standardised, clock
        self.provider = None
        self.heading_reference = self.recipe.make().heading_reference  # the north every estimate will be counted from
        self._ios_raw: bool | None = None if platform is None else platform_conventions(platform, standardised)
        self._acc_source: str | None = None
        self._mag_source: str | None = "magnetometeruncalibrated" if recipe.calibration is not None else None
        self._gyro_source: str | None = None
        self._gravity_tail: tuple[np.ndarray, np.ndarray] | None = None
        # messages
        self._next_id: int | None = None
        self._held: dict[int, PushMessage] = {}
        self.gaps = 0
        self.last_gap: dict | None = None
        self.dropped = 0  # samples dropped: late messages, late samples, a full reorder buffer
        self.samples = 0  # samples accepted
        self.ignored = 0  # payload entries not used (unknown names, streams not chosen)
        self.duplicates = 0
        self.warnings: list[str] = []
        self._noted: dict[str, None] = {}  # insertion-ordered: the oldest forgotten first
        # heading, steps, track
        self.first_t_s: float | None = None
        self.latest_t_s: float | None = None
        self._latest_at = 0.0  # the wall clock when latest_t_s was last set
        self.estimate: Any = None
        self.live = LiveTrack(pipeline.steps, self.profile, self.start_xy_m, self.limits, plan, match, start_known,
                              self.note)
        self.version = 0  # bumped at every change the state shows
        now = clock()
        self.last_seen = now
        self._bucket = self.limits.max_samples_per_s * self.limits.burst_s
        self._bucket_at = now

    # --- messages -------------------------------------------------------------------------------

    def note(self, text: str) -> None:
        """A warning of this session, said once, the last few kept for the state."""
        if text in self._noted:
            return
        self._noted[text] = None
        while len(self._noted) > self.limits.noted_kept:
            del self._noted[next(iter(self._noted))]
        self.warnings = (self.warnings + [text])[-self.limits.warnings_kept:]

    def take_rate(self, n: int) -> bool:
        """Whether ``n`` more samples fit the session's rate bucket (taken when they do)."""
        now = self.clock()
        lim = self.limits
        self._bucket = min(lim.max_samples_per_s * lim.burst_s,
                           self._bucket + (now - self._bucket_at) * lim.max_samples_per_s)
        self._bucket_at = now
        if n > self._bucket:
            return False
        self._bucket -= n
        return True

    def accept(self, msg: PushMessage) -> dict:
        """Take a checked message: hold, release in order, declare gaps; what became of it.

        Raises
        ------
        PushError
            Its samples lie more than the reorder window before what was released (time going backwards).
        """
        self.last_seen = self.clock()
        self.ignored += msg.ignored
        for name in sorted(msg.names_ignored):
            self.note(f"sensor {name!r}: not used (ignored)")
        mid = msg.message_id
        if mid in self._held:
            self.duplicates += 1
            return {"status": "duplicate", "messageId": mid}
        if self._next_id is not None and mid < self._next_id:
            n = msg.n_samples
            self.dropped += n
            self.version += 1
            self.note(f"message {mid} came after the reorder window: {n} samples dropped")
            return {"status": "late", "messageId": mid, "dropped": n}
        span = msg.time_span_s()
        self._check_ahead(mid, span)
        released = self.provider.released_until_s if self.provider is not None else -math.inf
        if span is not None and span[0] < released - self.limits.reorder_window_s:
            raise PushError(f"time going backwards: message {mid}'s first sample is "
                            f"{released - span[0]:.3f} s before the samples already processed "
                            f"(the reorder window is {self.limits.reorder_window_s:g} s)")
        self._held[mid] = msg
        if self._next_id is None and mid == 0:
            self._next_id = 0
        self._release()
        return {"status": "accepted", "messageId": mid, "held": len(self._held)}

    def _check_ahead(self, mid: int, span: tuple[float, float] | None) -> None:
        """Refuse a message whose id or samples jump implausibly far ahead (``max_id_jump``, ``max_ahead_s``)."""
        lim = self.limits
        expected = self._next_id if self._next_id is not None else min(self._held, default=None)
        if expected is not None and mid - expected > lim.max_id_jump:
            raise PushError(f"'messageId': expected at most {lim.max_id_jump} past the next one ({expected}), "
                            f"found {mid}")
        if span is None:
            return
        starts = [s[0] for m in self._held.values() if (s := m.time_span_s()) is not None]
        since = self.latest_t_s if self.latest_t_s is not None else min(starts + [span[0]])
        # plus the wall-clock time since then: a phone whose samples stopped (while some messages came) may go on
        allowed = lim.max_ahead_s + (self.clock() - self._latest_at if self.latest_t_s is not None else 0.0)
        if span[1] - since > allowed:
            raise PushError(f"time jumping ahead: message {mid} has a sample {span[1] - since:.3f} s past the "
                            f"session's latest (expected at most {allowed:.0f} s)")

    def _release(self) -> None:
        """Release the held messages in order; a missing one held too long is a gap."""
        while True:
            while self._next_id is not None and self._next_id in self._held:
                self._process(self._held.pop(self._next_id))
                self._next_id += 1
            if not self._held or not self._overdue():
                return
            first = min(self._held)
            if self._next_id is not None:
                missing = first - self._next_id
                self.gaps += missing
                t = self.latest_t_s if self.latest_t_s is not None else 0.0
                self.last_gap = {"t_s": round(t - (self.first_t_s or t), 3), "missing": missing,
                                 "message_ids": [self._next_id, first - 1]}
                self.version += 1
            self._next_id = first

    def _overdue(self) -> bool:
        """Whether the held messages waited long enough for the missing one."""
        if (len(self._held) > self.limits.max_held_messages
                or sum(m.n_samples for m in self._held.values()) > self.limits.max_held_samples):
            return True
        spans = [s for m in self._held.values() if (s := m.time_span_s()) is not None]
        if not spans:
            return len(self._held) > 1
        newest = max(s[1] for s in spans)
        oldest = min(s[0] for s in spans)
        since = self.latest_t_s if self.latest_t_s is not None else oldest
        return newest - since > self.limits.reorder_window_s

    def flush(self) -> None:
        """Release every held message (the end of a session): the missing ones are gaps."""
        while self._held:
            first = min(self._held)
            if self._next_id is not None and first > self._next_id:
                self.gaps += first - self._next_id
            self._next_id = first
            while self._next_id in self._held:
                self._process(self._held.pop(self._next_id))
                self._next_id += 1
        if self.provider is not None:
            ests = self.provider.flush()
            if ests:
                self.estimate = ests[-1]
                self.live.add_estimates(ests)
        self.live.detect(final=True)
        self.version += 1

    # --- one released message -------------------------------------------------------------------

    def _android(self, msg: PushMessage) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """The message's samples in Android's frame and SI units (the platform decided on the first one)."""
        if self._ios_raw is None:
            au = msg.samples.get("accelerometeruncalibrated")
            self.platform = guess_platform("totalacceleration" in msg.samples, None if au is None else au[1])
            self._ios_raw = platform_conventions(self.platform, self.standardised)
            self.note(f"the phone's platform not given (?platform=android|ios on the push URL): {self.platform} "
                      "assumed")
        out = {}
        for name, (t, v) in msg.samples.items():
            out[name] = (t, v * to_android_scale(SENSORS_BY_NAME[name], self._ios_raw))
        return out

    def _choose(self, have: dict) -> None:
        """The accelerometer, gyroscope and magnetometer streams, each chosen once (module docstring)."""
        if self._acc_source is None:
            for src, needs in (("totalacceleration", ("totalacceleration",)),
                               ("accelerometer+gravity", ("accelerometer", "gravity")),
                               ("accelerometeruncalibrated", ("accelerometeruncalibrated",))):
                if all(n in have for n in needs):
                    self._acc_source = src
                    break
        if self._gyro_source is None:
            self._gyro_source = next((n for n in ("gyroscope", "gyroscopeuncalibrated") if n in have), None)
        if self._mag_source is None:
            self._mag_source = next((n for n in ("magnetometer", "magnetometeruncalibrated") if n in have), None)

    def _acc_samples(self, have: dict) -> tuple[np.ndarray, np.ndarray] | None:
        src = self._acc_source
        if src is None:
            return None
        if src != "accelerometer+gravity":
            return have.get(src)
        lin, grav = have.get("accelerometer"), have.get("gravity")
        if lin is None or grav is None:
            return None
        gt, gv = grav
        if self._gravity_tail is not None:  # the previous message's last gravity: the boundary interpolates
            gt, gv = np.r_[self._gravity_tail[0], gt], np.vstack([self._gravity_tail[1], gv])
        order = np.argsort(gt, kind="stable")
        gt, gv = gt[order], gv[order]
        self._gravity_tail = (gt[-1:], gv[-1:])
        g = np.column_stack([np.interp(lin[0], gt, gv[:, j]) for j in range(3)])
        return lin[0], lin[1] + g

    def _process(self, msg: PushMessage) -> None:
        """A released message's samples into the provider in time order; the accepted ones kept and recorded."""
        have = self._android(msg)
        self._choose(have)
        parts = []
        acc = self._acc_samples(have)
        if acc is not None:
            parts.append((0, acc))
        for kind, src in ((1, self._gyro_source), (2 if self._mag_source == "magnetometer" else 3, self._mag_source)):
            if src is not None and src in have:
                parts.append((kind, have[src]))
        used = {self._gyro_source, self._mag_source,
                *(("accelerometer", "gravity") if self._acc_source == "accelerometer+gravity" else (self._acc_source,))}
        self.ignored += sum(len(t) for n, (t, _) in have.items() if n not in used)
        if not parts:
            return
        kinds = np.concatenate([np.full(len(t), k, dtype=np.int64) for k, (t, _) in parts])
        ts = np.concatenate([t for _, (t, _) in parts])
        vs = np.vstack([v for _, (_, v) in parts])
        order = np.lexsort((np.asarray(TIE_RANK)[kinds], ts))  # equal times in the heading step's TIE_ORDER
        self._feed(kinds[order], ts[order], vs[order])

    def _feed(self, kinds: np.ndarray, ts: np.ndarray, vs: np.ndarray) -> None:
        if self.provider is None:
            when = _dt.datetime.fromtimestamp(float(ts[0]), tz=_dt.timezone.utc) if 0 < ts[0] < 4e9 else None
            self.provider = self.recipe.make(when_utc=when)
            self.first_t_s = float(ts[0])
            if self.recorder is not None:
                self.recorder.start(when)
        prov, push = self.provider, self.provider.push
        late, full = prov.late_samples, prov.dropped_samples
        ok = np.ones(len(ts), dtype=bool)
        ests: list = []
        for i, (k, t, x, y, z) in enumerate(zip(kinds.tolist(), ts.tolist(), vs[:, 0].tolist(), vs[:, 1].tolist(),
                                                vs[:, 2].tolist(), strict=True)):
            out = push(t, _KIND_NAMES[k], (x, y, z))
            if prov.late_samples != late or prov.dropped_samples != full:
                late, full = prov.late_samples, prov.dropped_samples
                ok[i] = False
                continue
            if out:
                ests.extend(out)
        n_bad = int((~ok).sum())
        if n_bad:
            self.dropped += n_bad
            self.note(f"{self.dropped} samples dropped as later than the provider's reorder window")
        kinds, ts, vs = kinds[ok], ts[ok], vs[ok]
        self.samples += len(ts)
        if len(ts):
            self.latest_t_s = max(self.latest_t_s or -math.inf, float(ts[-1]))
            self._latest_at = self.clock()
        if self.recorder is not None:
            for k in range(4):
                sel = kinds == k
                if sel.any():
                    self.recorder.append(_STREAM_OF_KIND[k], ts[sel], vs[sel])
        if ests:
            self.estimate = ests[-1]
            self.live.add_estimates(ests)
        acc, gyro = kinds == 0, kinds == 1
        self.live.add_samples(np.column_stack([ts[acc], vs[acc]]), np.column_stack([ts[gyro], vs[gyro]]))
        self.version += 1

    # --- what is shown --------------------------------------------------------------------------

    @property
    def track(self) -> list[tuple[float, float]]:
        """The committed track: the start, then one point a step, map metres."""
        return self.live.track

    @property
    def step_times_s(self) -> list[float]:
        """The committed steps' times, s on the phone's clock (unix seconds)."""
        return self.live.step_times_s

    @property
    def step_headings_rad(self) -> list[float]:
        """The committed steps' headings, rad clockwise from the map's +y."""
        return self.live.step_headings_rad

    @property
    def step_strides_m(self) -> list[float]:
        """The committed steps' strides, m."""
        return self.live.step_strides_m

    def idle_s(self) -> float:
        """Wall-clock seconds since the last message."""
        return self.clock() - self.last_seen

    def state(self, with_track: bool = True, track_from: int = 0) -> dict:
        """The session's state (docs/serve.md): heading, steps, position, gaps, counts; track points from ``track_from``."""
        e = self.estimate
        here = self.live.here()
        t = None if self.latest_t_s is None else round(self.latest_t_s - self.first_t_s, 6)
        acc = None if e is None or not math.isfinite(e.accuracy_deg) else float(e.accuracy_deg)
        s = {
            "id": self.id, "device_id": self.device_id, "session_id": self.session_id, "t_s": t,
            "heading_deg": None if e is None else float(e.heading_deg),
            "heading_t_s": None if e is None else round(float(e.t_s) - self.first_t_s, 6),
            "heading_reference": self.heading_reference,
            "accuracy_deg": acc, "disturbed": bool(e.disturbed) if e is not None else False,
            "steps": self.live.steps, "steps_committed": len(self.live.track) - 1,
            "x_m": float(here[0]), "y_m": float(here[1]), "level": None,
            "gaps": self.gaps, "last_gap": self.last_gap, "samples": self.samples, "dropped": self.dropped,
            "ignored": self.ignored, "warnings": list(self.warnings),
        }
        if with_track:
            s["track_from"] = track_from
            s["track"] = [[x, y] for x, y in self.track[track_from:]]
        return s
