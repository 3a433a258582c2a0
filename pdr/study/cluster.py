"""Tasks on a Dask cluster, every fault bounded in time and said in one line.

:func:`run_on_cluster` is what :func:`pdr.study.runner.run_tasks` does with ``scheduler=``. An
address is checked first (:func:`check_scheduler`: ``tcp://HOST:PORT`` or ``tls://HOST:PORT``, no
credentials, which are never echoed back), then the peer is probed before Dask is given it: a TCP
connection within the connect timeout, and for ``tcp://`` the first bytes a Dask scheduler sends
unasked (its handshake, a small framed message). So a port that accepts and never speaks, or a
peer that is not Dask (a web server's ``HTTP/1.1 400``, read by Dask as a 3 EiB frame), is a
:class:`ClusterError` in seconds, not a hang or a third-party traceback. ``tls://`` needs Dask's
TLS settings (``distributed.comm.tls.*``); without them it is refused at once.

Then the run is watched, each limit an environment variable (seconds):

- ``PDR_SCHEDULER_TIMEOUT_S`` (10): connecting, the probe, the client's handshake;
- ``PDR_WORKER_WAIT_S`` (10): how long a scheduler may have no worker, at the start (none
  joined) or during the run (every worker lost); the tasks not done then fail with that reason;
- ``PDR_FIRST_TASK_TIMEOUT_S`` (600): the longest wait for the first result (workers import pdr
  and compile the heading step first);
- ``PDR_TASK_TIMEOUT_S`` (600): the longest wait for each next result.

A worker lost while it runs a task is Dask's to retry on another worker (``distributed``'s
``allowed-failures``); a task that still fails (``KilledWorker``) is that task's failure, with its
reason; the others go on. Dask's own log lines are silenced while pdr's client runs (every failure
is pdr's one line). A failure is a :class:`ClusterError` (a :class:`~pdr.errors.ConfigError`:
exit 2 in the CLI).
"""

from __future__ import annotations

import contextlib
import logging
import os
import socket
import struct
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any
from urllib.parse import urlsplit

from pdr.errors import ConfigError

__all__ = ["ClusterError", "ClusterLimits", "check_scheduler", "probe_scheduler", "run_on_cluster"]

#: Largest first message a Dask scheduler's handshake may be, bytes (it is about 100).
MAX_HANDSHAKE_BYTES = 65536


class ClusterError(ConfigError):
    """The cluster cannot run the tasks: no Dask scheduler at the address, no worker, no result in time."""


@dataclass(frozen=True)
class ClusterLimits:
    """The time limits of a cluster run, seconds (see the module docstring)."""

    connect_s: float = 10.0
    worker_wait_s: float = 10.0
    first_task_s: float = 600.0
    task_s: float = 600.0
    poll_s: float = 0.2

    @classmethod
    def from_env(cls) -> ClusterLimits:
        """The limits, each from its ``PDR_*_S`` variable when set (a positive number of seconds)."""
        kw = {}
        for field_name, var in (("connect_s", "PDR_SCHEDULER_TIMEOUT_S"), ("worker_wait_s", "PDR_WORKER_WAIT_S"),
                                ("first_task_s", "PDR_FIRST_TASK_TIMEOUT_S"), ("task_s", "PDR_TASK_TIMEOUT_S")):
            raw = os.environ.get(var)
            if raw is None or raw == "":
                continue
            try:
                v = float(raw)
            except ValueError:
                v = float("nan")
            if not (0 < v <= 86400):
                raise ConfigError(f"{var}: expected seconds in (0, 86400], found {raw[:40]!r}")
            kw[field_name] = v
        return cls(**kw)


def _redacted(address: str) -> str:
    """The address with any ``user:password@`` replaced by ``***@`` (never shown)."""
    scheme, sep, rest = str(address).partition("://")
    if not sep:
        return str(address)[:200]
    netloc, slash, tail = rest.partition("/")
    if "@" in netloc:
        netloc = "***@" + netloc.rpartition("@")[2]
    return f"{scheme}://{netloc}{slash}{tail}"[:200]


def check_scheduler(address: str) -> str:
    """A Dask scheduler address ``tcp://HOST:PORT`` (or ``tls://``), checked; raises ConfigError otherwise.

    Credentials (``tcp://user:pw@host:1``) are refused, and the message shows them as ``***``.

    Examples
    --------
    >>> check_scheduler("tcp://127.0.0.1:8786")
    'tcp://127.0.0.1:8786'
    >>> check_scheduler("tcp://me:secret@10.0.0.1:8786")
    Traceback (most recent call last):
    ...
    pdr.errors.ConfigError: --scheduler tcp://***@10.0.0.1:8786: expected an address without credentials ...
    """
    shown = _redacted(address)
    try:
        u = urlsplit(str(address))
        port = u.port
        user = u.username is not None or u.password is not None
    except ValueError:
        port, u, user = None, None, False
    if user:
        raise ConfigError(f"--scheduler {shown}: expected an address without credentials (Dask takes none in it; "
                          "use TLS certificates), found a user name or password")
    if (u is None or u.scheme not in ("tcp", "tls") or not u.hostname or port is None or u.path not in ("", "/")
            or u.query or u.fragment or any(c.isspace() or not c.isprintable() for c in str(address))):
        raise ConfigError(f"--scheduler: expected a Dask scheduler address tcp://HOST:PORT, found {shown!r}")
    return str(address)


def _recv_exactly(sock: socket.socket, n: int, deadline: float) -> bytes:
    buf = bytearray()
    while len(buf) < n:
        left = deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError
        sock.settimeout(left)
        chunk = sock.recv(n - len(buf))
        if not chunk:
            raise ConnectionResetError
        buf += chunk
    return bytes(buf)


def _looks_like_dask(message: bytes) -> bool:
    """True for a framed Dask message: a frame count, the frame lengths, the frames within the message."""
    if len(message) < 16:
        return False
    (nframes,) = struct.unpack_from("Q", message)
    if not 1 <= nframes <= 64 or len(message) < 8 * (1 + nframes):
        return False
    lengths = struct.unpack_from(f"{nframes}Q", message, 8)
    return sum(lengths) == len(message) - 8 * (1 + nframes)


def probe_scheduler(address: str, timeout_s: float) -> None:
    """Connect to ``address`` and, for ``tcp://``, read the Dask handshake a scheduler sends first.

    Raises
    ------
    ClusterError
        No connection, no handshake within ``timeout_s``, or bytes that are not a Dask message.
    """
    u = urlsplit(address)
    shown = _redacted(address)
    deadline = time.monotonic() + timeout_s
    try:
        sock = socket.create_connection((u.hostname, u.port), timeout=timeout_s)
    except TimeoutError:
        raise ClusterError(f"--scheduler {shown}: expected a Dask scheduler, found no connection within "
                           f"{timeout_s:g} s (PDR_SCHEDULER_TIMEOUT_S)") from None
    except OSError as e:
        raise ClusterError(f"--scheduler {shown}: expected a Dask scheduler, found none "
                           f"({e.strerror or type(e).__name__})") from None
    with sock:
        if u.scheme != "tcp":
            return  # a TLS peer speaks after the client's hello: Dask's own handshake checks it
        try:
            head = _recv_exactly(sock, 8, deadline)
            (n,) = struct.unpack("Q", head)
            if not 16 <= n <= MAX_HANDSHAKE_BYTES:
                raise ValueError
            ok = _looks_like_dask(_recv_exactly(sock, n, deadline))
        except TimeoutError:
            raise ClusterError(f"--scheduler {shown}: expected a Dask scheduler, found a peer that accepts the "
                               f"connection but sends no Dask handshake within {timeout_s:g} s "
                               "(PDR_SCHEDULER_TIMEOUT_S)") from None
        except (OSError, ValueError):
            ok = False
        if not ok:
            raise ClusterError(f"--scheduler {shown}: expected a Dask scheduler, found a peer that does not speak "
                               "Dask's protocol")


@contextlib.contextmanager
def _quiet_dask() -> Iterator[None]:
    """Dask's and its event loop's log lines silenced (pdr says what failed, in one line)."""
    names = ("distributed", "tornado", "asyncio", "bokeh")
    # a child with a level of its own (distributed.client...) passes its records to its parent's handlers
    children = [n for n in list(logging.root.manager.loggerDict) if n.split(".")[0] in names]
    loggers = [logging.getLogger(n) for n in dict.fromkeys((*names, *children))]
    old = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for lg, level in zip(loggers, old, strict=True):
            lg.setLevel(level)


def _bounded(fn: Callable[[], Any], timeout_s: float, what: str) -> Any:
    """``fn()`` in a helper thread, waited for at most ``timeout_s``; its exception re-raised here."""
    box: dict[str, Any] = {}

    def target() -> None:
        try:
            box["value"] = fn()
        except BaseException as e:  # noqa: BLE001 - handed to the caller's thread
            box["error"] = e

    t = threading.Thread(target=target, daemon=True, name="pdr-dask-connect")
    t.start()
    t.join(timeout_s)
    if t.is_alive():
        raise ClusterError(f"{what}: no answer within {timeout_s:g} s (PDR_SCHEDULER_TIMEOUT_S)")
    if "error" in box:
        raise box["error"]
    return box["value"]


def _tls_configured() -> bool:
    import dask

    tls = dask.config.get("distributed.comm.tls", default={}) or {}
    client = tls.get("client", {}) or {}
    return bool(tls.get("ca-file") and client.get("cert"))


def _connect(address: str, limits: ClusterLimits) -> Any:
    from dask.distributed import Client

    shown = _redacted(address)
    if address.startswith("tls://") and not _tls_configured():
        raise ClusterError(f"--scheduler {shown}: expected Dask's TLS settings for a tls:// scheduler "
                           "(distributed.comm.tls.ca-file, .client.cert, .client.key in the Dask config), found none")
    probe_scheduler(address, limits.connect_s)
    try:
        return _bounded(lambda: Client(address, timeout=f"{limits.connect_s}s", set_as_default=False),
                        limits.connect_s + 5.0, f"--scheduler {shown}")
    except ClusterError:
        raise
    except Exception as e:  # noqa: BLE001 - whatever Dask raises, one line
        raise ClusterError(f"--scheduler {shown}: could not connect to the Dask scheduler ({_one_line(e)})") from None


def _one_line(e: BaseException) -> str:
    return f"{type(e).__name__}: {' '.join(str(e).split())[:200]}"


def _workers(client: Any) -> int:
    try:
        return len(client.scheduler_info().get("workers", {}))
    except Exception:  # noqa: BLE001 - no answer counts as none
        return 0


def _wait_for_a_worker(client: Any, shown: str, limits: ClusterLimits) -> None:
    deadline = time.monotonic() + limits.worker_wait_s
    while _workers(client) == 0:
        if time.monotonic() > deadline:
            raise ClusterError(f"--scheduler {shown}: expected a Dask cluster with workers, found a scheduler with "
                               f"none after {limits.worker_wait_s:g} s (PDR_WORKER_WAIT_S)")
        time.sleep(min(limits.poll_s, 0.2))


def run_on_cluster(call: Callable[..., Any], fn: Callable, items: list, scheduler: Any, bar: Any,
                   failed: Callable[[int, BaseException], Any]) -> list:
    """``call(fn, i, item)`` for every item on a Dask cluster; one outcome per item, in order.

    Parameters
    ----------
    call : the task function (returns the outcome of one item)
    fn, items : what :func:`pdr.study.runner.run_tasks` was given
    scheduler : an address, or a ``dask.distributed.Client`` already connected (its owner's to close)
    bar : a tqdm bar or None
    failed : ``failed(i, error)`` makes the outcome of a task that did not run or return

    Raises
    ------
    ClusterError
        dask missing, no scheduler at the address, or no worker (see the module docstring).
    """
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        raise ConfigError(
            "--scheduler: expected dask.distributed installed (pip install 'pdr[cluster]'), found it missing"
        ) from None
    limits = ClusterLimits.from_env()
    own = not hasattr(scheduler, "submit")
    quiet = _quiet_dask() if own else contextlib.nullcontext()
    with quiet:
        if own:
            address = check_scheduler(scheduler)
            shown = _redacted(address)
            client = _connect(address, limits)
        else:
            client, shown = scheduler, "the Dask client"
        try:
            if own:
                _wait_for_a_worker(client, shown, limits)
            return _watch(client, call, fn, items, bar, failed, limits, shown)
        finally:
            if own:
                with contextlib.suppress(Exception):
                    client.close(timeout=min(limits.connect_s, 5.0))


def _watch(client: Any, call: Callable, fn: Callable, items: list, bar: Any, failed: Callable,
           limits: ClusterLimits, shown: str) -> list:
    """Submit every item, collect the results; fail what is left when a limit is passed."""
    from dask.distributed import as_completed

    tag = f"{os.getpid()}-{id(items)}-{time.monotonic_ns()}"
    futs = [client.submit(call, fn, i, it, pure=False, key=f"pdr-task-{i}-{tag}") for i, it in enumerate(items)]
    index = {f.key: i for i, f in enumerate(futs)}
    out: list[Any] = [None] * len(items)
    pending = set(futs)
    # the client is not the process's default (set_as_default=False): give as_completed its loop
    ready = as_completed(futs, loop=client.loop)
    last = time.monotonic()
    first = True
    no_worker_since: float | None = None
    while pending:
        try:
            done = [f for f in ready.next_batch(block=False) if f in pending]
        except Exception as e:  # noqa: BLE001 - the connection lost under the wait
            _fail_rest(client, pending, index, out, failed, f"{shown}: lost the cluster ({_one_line(e)})")
            break
        if not done:
            time.sleep(limits.poll_s)
        pending.difference_update(done)
        now = time.monotonic()
        for f in done:
            i = index[f.key]
            try:
                out[i] = f.result()
            except Exception as e:  # noqa: BLE001 - a worker lost (retried by Dask, then given up), a task not sent
                out[i] = failed(i, ClusterError(f"cluster task failed: {_one_line(e)}"))
            if bar is not None:
                bar.update(1)
        if done:
            last, first = now, False
        if not pending:
            break
        reason = None
        if _workers(client) == 0:
            no_worker_since = now if no_worker_since is None else no_worker_since
            if now - no_worker_since > limits.worker_wait_s:
                reason = (f"{shown}: every worker of the cluster was lost and none joined within "
                          f"{limits.worker_wait_s:g} s (PDR_WORKER_WAIT_S)")
        else:
            no_worker_since = None
        limit, var = (limits.first_task_s, "PDR_FIRST_TASK_TIMEOUT_S") if first else (limits.task_s, "PDR_TASK_TIMEOUT_S")
        if reason is None and now - last > limit:
            reason = f"{shown}: no result from the cluster for {limit:g} s ({var})"
        if reason is None and getattr(client, "status", "running") not in ("running", "connecting", "newly-created"):
            reason = f"{shown}: lost the connection to the scheduler"
        if reason is not None:
            _fail_rest(client, pending, index, out, failed, reason)
            break
    return out


def _fail_rest(client: Any, pending: set, index: dict, out: list, failed: Callable, reason: str) -> None:
    with contextlib.suppress(Exception):
        client.cancel(list(pending), force=True)
    for f in pending:
        i = index[f.key]
        out[i] = failed(i, ClusterError(reason))
