"""The intake of the heading step (reorder buffer, late samples, strays, sessions) and its entry points (compiled)."""

from __future__ import annotations

import math

import numpy as np

from pdr.heading_step.core import core_event, core_reset
from pdr.heading_step.jit import batch, fill, inner, pycall, pyjit
from pdr.heading_step.layout import (
    CO_NODES_LOGGED,
    CO_SESSION,
    IN_JUMP,
    IN_LATE,
    IN_N_JUMP,
    IN_NEWEST,
    IN_QH,
    IN_QN,
    IN_RELEASED,
    IN_REST,
    IN_SESSIONS,
    IN_STRAYS,
    IN_WORK,
    N_CO,
    N_HEAD,
    N_IN,
    N_PAR,
    N_ROW,
    N_ST,
    O_CO,
    O_IN,
    OUT_SLACK,
    P_MAX_GAP,
    P_WINDOW,
    Q_COLS,
    R_ACC_DEG,
    R_CAL,
    R_DEV_DEG,
    R_DISTURBED,
    R_HEAD_DEG,
    R_T,
    SAMPLE_LIMITS2,
    SESSION_CONFIRM,
    TIE_ORDER,
    TIE_RANK,
)


@inner
def _release(p, st, q, rf, out, n_out, nodes, upto):
    """Process the buffered samples up to ``upto`` in (time, kind, arrival) order (``q`` None: no buffer)."""
    if q is None:  # the batch's events come in order, nothing is held: pruned before typing, nothing compiled
        return n_out
    while st[O_IN + IN_QN] > 0 and q[int(st[O_IN + IN_QH]), 0] <= upto:
        h = int(st[O_IN + IN_QH])
        t = q[h, 0]
        st[O_IN + IN_QH] += 1.0
        st[O_IN + IN_QN] -= 1.0
        st[O_IN + IN_RELEASED] = t
        if core_event(p, st, rf, int(q[h, 1]), t, q[h, 2], q[h, 3], q[h, 4], out, n_out, nodes):
            n_out += 1
    if st[O_IN + IN_QN] == 0:
        st[O_IN + IN_QH] = 0.0
    return n_out


@inner
def _straight(p, st, rf, out, n_out, nodes, k, t, x, y, z):
    """A sample in order with nothing held: straight through :func:`core_event`."""
    st[O_IN + IN_RELEASED] = t
    if t > st[O_IN + IN_NEWEST]:
        st[O_IN + IN_NEWEST] = t
    if core_event(p, st, rf, k, t, x, y, z, out, n_out, nodes):
        n_out += 1
    return n_out


@inner
def _accept(p, st, q, rf, out, n_out, nodes, k, t, x, y, z):
    """A sample into the reorder buffer (``q`` None: straight through), then what is due released.

    Every function of the step is inlined where it is called (``forceinline``): one call site of
    :func:`_straight` here (and of this in :func:`intake_push`), else the whole step would be
    compiled once more per site.
    """
    if q is not None:  # None: the batch, no buffer (pruned before typing)
        if p[P_WINDOW] != 0.0 or st[O_IN + IN_QN] != 0:
            return _hold(p, st, q, rf, out, n_out, nodes, k, t, x, y, z)
    return _straight(p, st, rf, out, n_out, nodes, k, t, x, y, z)


@inner
def _hold(p, st, q, rf, out, n_out, nodes, k, t, x, y, z):
    """The sample held in the reorder buffer (stable, by time then kind), then what is due released."""
    qh, qn = int(st[O_IN + IN_QH]), int(st[O_IN + IN_QN])
    if qh + qn >= q.shape[0]:  # compact to the front
        for i in range(qn):
            for j in range(Q_COLS):
                q[i, j] = q[qh + i, j]
        qh = 0
        st[O_IN + IN_QH] = 0.0
    pos = qh + qn  # stable insertion: after every held sample of the same time and an earlier or equal tie rank
    rk = TIE_RANK[k]
    while pos > qh and (q[pos - 1, 0] > t or (q[pos - 1, 0] == t and TIE_RANK[int(q[pos - 1, 1])] > rk)):
        for j in range(Q_COLS):
            q[pos, j] = q[pos - 1, j]
        pos -= 1
    q[pos, 0], q[pos, 1], q[pos, 2], q[pos, 3], q[pos, 4] = t, k, x, y, z
    st[O_IN + IN_QN] = qn + 1
    if t > st[O_IN + IN_NEWEST]:
        st[O_IN + IN_NEWEST] = t
    return _release(p, st, q, rf, out, n_out, nodes, st[O_IN + IN_NEWEST] - p[P_WINDOW])


@pyjit
def intake_reset(p, st):
    """A fresh provider: every stage, the buffer and the counters."""
    fill(st, O_CO, O_CO + N_CO, 0.0)
    core_reset(p, st)
    fill(st, O_IN, O_IN + N_IN, 0.0)
    st[O_IN + IN_NEWEST] = st[O_IN + IN_RELEASED] = -np.inf
    st[O_IN + IN_SESSIONS] = 1.0


@inner
def intake_push(p, st, q, rf, out, n_out, nodes, k, t, x, y, z):
    """One sample as it arrives; returns the number of rows in ``out``.

    Dropped when late, held when far ahead or far behind (a new session or a stray), else buffered for
    ``reorder_window_s`` and released in time order through :func:`core_event`. ``q`` None: no
    buffer (the events come in order); ``rf`` None: no hard-iron refinement (both then compiled out).
    """
    w = O_IN + IN_WORK  # st[w:w + 40]: the samples to work through (this one, or a session's held ones)
    st[w], st[w + 1], st[w + 2], st[w + 3], st[w + 4] = k, t, x, y, z
    nw, i = 1, 0
    max_gap = p[P_MAX_GAP]
    while i < nw:
        k, t, x, y, z = int(st[w + 5 * i]), st[w + 5 * i + 1], st[w + 5 * i + 2], st[w + 5 * i + 3], st[w + 5 * i + 4]
        i += 1
        # far: more than max_gap ahead of the newest sample, or behind the last one processed (a
        # clock that jumped either way); held until SESSION_CONFIRM of them say it is a new session
        far = st[O_IN + IN_NEWEST] > -np.inf and (t > st[O_IN + IN_NEWEST] + max_gap
                                                  or t < st[O_IN + IN_RELEASED] - max_gap)
        if not far and t < st[O_IN + IN_RELEASED]:
            st[O_IN + IN_LATE] += 1.0  # later than the reorder window: dropped
            continue
        nj = int(st[O_IN + IN_N_JUMP])
        if nj > 0:  # samples far from the rest, held: a new session, or strays?
            if far:
                for j in range(5):
                    st[O_IN + IN_JUMP + 5 * nj + j] = st[w + 5 * (i - 1) + j]
                nj += 1
                st[O_IN + IN_N_JUMP] = nj
                if nj < SESSION_CONFIRM:
                    continue
                # a new session: what the buffer holds ends the old one, every stage starts again,
                # then the held samples go first, before the rest of the work
                n_rest = nw - i  # the rest goes behind the held samples (at most 8 in all)
                rest = O_IN + IN_REST
                for j in range(5 * n_rest):
                    st[rest + j] = st[w + 5 * i + j]
                for j in range(5 * nj):
                    st[w + j] = st[O_IN + IN_JUMP + j]
                for j in range(5 * n_rest):
                    st[w + 5 * nj + j] = st[rest + j]
                nw, i = nj + n_rest, 0
                st[O_IN + IN_N_JUMP] = 0.0
                n_out = _release(p, st, q, rf, out, n_out, nodes, np.inf)
                core_reset(p, st)
                st[O_CO + CO_SESSION] += 1.0
                st[O_IN + IN_QN] = st[O_IN + IN_QH] = 0.0
                st[O_IN + IN_NEWEST] = st[O_IN + IN_RELEASED] = -np.inf
                st[O_IN + IN_SESSIONS] += 1.0
                continue
            st[O_IN + IN_STRAYS] += nj  # the stream went on where it was: they were strays
            st[O_IN + IN_N_JUMP] = 0.0
        if far:
            for j in range(5):
                st[O_IN + IN_JUMP + j] = st[w + 5 * (i - 1) + j]
            st[O_IN + IN_N_JUMP] = 1.0
            continue
        n_out = _accept(p, st, q, rf, out, n_out, nodes, k, t, x, y, z)
    return n_out


# === entry points ===============================================================================
@inner
def _provider_call(buf, rf, t, mask, a0, a1, a2, b0, b1, b2):
    """:func:`provider_call` and :func:`provider_call_fixed` (``rf`` None: no refinement, compiled out)."""
    p = buf[:N_PAR]
    st = buf[N_PAR:N_PAR + N_ST]
    qo = buf[N_HEAD:].reshape((buf.shape[0] - N_HEAD) // N_ROW, N_ROW)
    cap = (qo.shape[0] - OUT_SLACK) // 2
    q = qo[:cap]
    out = qo[cap:]
    nodes = qo[:0]  # the node log: not kept by the provider
    n = np.int64(0)
    if mask & 16:
        st[O_IN + IN_STRAYS] += st[O_IN + IN_N_JUMP]
        st[O_IN + IN_N_JUMP] = 0.0
        n = _release(p, st, q, rf, out, n, nodes, np.inf)
    elif not math.isfinite(t):
        n = -2
    elif int(st[O_IN + IN_QN]) + 2 * OUT_SLACK > cap:
        n = -1
    else:
        for check in range(2):  # every sample of the call checked (0, in kind order) before any is taken (1, TIE_ORDER)
            for j in range(4):  # int64 kinds, never literal constants: the callees compiled once, for both entry points
                k = j if check == 0 else TIE_ORDER[j]
                if mask & (1 << k):
                    slot = 0  # the samples come in kind order: this one's place among those present
                    for i in range(k):
                        if mask & (1 << i):
                            slot += 1
                    if slot == 0:
                        x, y, z = a0, a1, a2
                    elif slot == 1:
                        x, y, z = b0, b1, b2
                    else:
                        e = N_PAR + N_ST + 3 * (slot - 2)
                        x, y, z = buf[e], buf[e + 1], buf[e + 2]
                    if check == 0:
                        if not x * x + y * y + z * z <= SAMPLE_LIMITS2[k]:  # NaN fails too
                            return -3 - k, 0.0, 0.0, 0.0, 0.0, False, 0
                    else:
                        n = intake_push(p, st, q, rf, out, n, nodes, np.int64(k), t, x, y, z)
    if n <= 0:
        return n, 0.0, 0.0, 0.0, 0.0, False, 0
    r = n - 1
    return (n, out[r, R_T], out[r, R_HEAD_DEG], out[r, R_DEV_DEG], out[r, R_ACC_DEG], bool(out[r, R_DISTURBED] != 0.0),
            int(out[r, R_CAL]))


@pycall
def provider_call(buf, t, mask, a0, a1, a2, b0, b1, b2):
    """``HeadingProvider.update`` / ``push`` / ``flush``: the samples of one call, in the order acc, gyro, mag, mag_uncal.

    One array to unbox (:func:`provider_buffer`): ``buf`` = parameters (:data:`N_PAR`), state
    (:data:`N_ST`), room for two more samples (:data:`N_EXTRA`), then (2 cap + :data:`OUT_SLACK`)
    rows of :data:`N_ROW`: the reorder buffer (its first cap rows, :data:`Q_COLS` columns used),
    then the rows written. ``mask`` bits: 1 acc, 2 gyro, 4 mag, 8 mag_uncal; the first kind
    present is ``a0, a1, a2``, the second ``b0, b1, b2``, a third and fourth in the extra room;
    16: end of input (the buffer released, held strays dropped). With the hard-iron refinement.

    Returns (n, then the first :data:`N_ESTIMATE` columns of the newest row, disturbed as a bool and
    the calibration as an int: what ``HeadingEstimate`` takes at once): n the rows written;
    −1: the buffer is full (nothing done; grow ``buf``); −2: ``t`` is not finite; −3 − kind: a
    sample of that kind is not finite or beyond :data:`SAMPLE_LIMITS` (nothing done). Allocates
    nothing: no reference counting.
    """
    return _provider_call(buf, buf, t, mask, a0, a1, a2, b0, b1, b2)


@pycall
def provider_call_fixed(buf, t, mask, a0, a1, a2, b0, b1, b2):
    """:func:`provider_call` without the hard-iron refinement (``refine`` None): its code compiled out."""
    return _provider_call(buf, None, t, mask, a0, a1, a2, b0, b1, b2)


@batch
def batch_run(ps, t0, v0, t1, v1, t2, v2, t3, v3, rows, nodes, rf):
    """The whole recording through :func:`intake_push`, in one loop: the streams merged as it goes.

    ``ps``: the parameters (:data:`N_PAR`) then the state (:data:`N_ST`), one array: the compiler
    then knows that a write to the state leaves every parameter as it was (two arrays might overlap),
    and keeps them in registers.

    ``t0, v0`` … ``t3, v3``: the accelerometer, gyroscope, magnetometer and raw magnetometer
    streams ((N,) times, (N, 3) values; empty when absent), each in time order; the next event is
    the earliest, equal times in :data:`TIE_ORDER`, then each stream's own order (the provider's order).
    Every row an event writes goes straight into ``rows`` (one per gyroscope sample once the tilt
    is ready: ``rows`` needs at least as many rows as there are gyroscope samples), every closed
    filter node into ``nodes``. Returns (rows written, nodes closed); nodes beyond ``nodes``' length
    are counted but not written (call again with more room). The parameters must have ``P_WINDOW`` 0 (the
    events are in order) and ``P_ALL_ROWS`` 1.
    """
    p = ps[:N_PAR]
    st = ps[N_PAR:N_PAR + N_ST]
    q = None  # no reorder buffer: the events are merged in order (its code compiled out)
    nr = np.int64(0)
    i0 = i1 = i2 = i3 = 0
    n0, n1, n2, n3 = t0.shape[0], t1.shape[0], t2.shape[0], t3.shape[0]
    while True:
        k, tb = -1, np.inf  # strictly earlier only: an equal time goes to the one looked at first (TIE_ORDER)
        if i1 < n1:
            k, tb = 1, t1[i1]
        if i0 < n0 and (k < 0 or t0[i0] < tb):
            k, tb = 0, t0[i0]
        if i2 < n2 and (k < 0 or t2[i2] < tb):
            k, tb = 2, t2[i2]
        if i3 < n3 and (k < 0 or t3[i3] < tb):
            k, tb = 3, t3[i3]
        # the sample read in its branch (an array variable assigned per event would count its references)
        if k == 0:
            x, y, z = v0[i0, 0], v0[i0, 1], v0[i0, 2]
            i0 += 1
        elif k == 1:
            x, y, z = v1[i1, 0], v1[i1, 1], v1[i1, 2]
            i1 += 1
        elif k == 2:
            x, y, z = v2[i2, 0], v2[i2, 1], v2[i2, 2]
            i2 += 1
        elif k == 3:
            x, y, z = v3[i3, 0], v3[i3, 1], v3[i3, 2]
            i3 += 1
        else:
            break
        nr = intake_push(p, st, q, rf, rows, nr, nodes, np.int64(k), tb, x, y, z)
    return nr, int(st[O_CO + CO_NODES_LOGGED])
