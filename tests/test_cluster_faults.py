"""``pdr study --scheduler``: every cluster fault is one line, exit 2, in bounded time (issue 21, item 5).

Real peers are started here: a socket server that accepts and stays silent, one that answers like a
web server, one that sends a frame header of exabytes, a closed port; a Dask ``LocalCluster`` with no
worker, and one whose worker dies under its task. The limits are made short through their
environment variables (``PDR_SCHEDULER_TIMEOUT_S``, ``PDR_WORKER_WAIT_S``).
"""

from __future__ import annotations

import os
import socket
import struct
import threading
import time

import pytest

from pdr.cli import main
from pdr.errors import ConfigError
from pdr.resources import traces_dir
from pdr.study.cluster import ClusterError, ClusterLimits, check_scheduler, probe_scheduler
from pdr.study.runner import run_tasks

WALK = traces_dir() / "hall_hand.pdr.zip"


class _Peer:
    """A TCP server on 127.0.0.1 that accepts every connection and then does ``reply`` (bytes, or None: silent)."""

    def __init__(self, reply: bytes | None):
        self.reply = reply
        self.srv = socket.socket()
        self.srv.bind(("127.0.0.1", 0))
        self.srv.listen(16)
        self.conns: list[socket.socket] = []
        self.address = f"tcp://127.0.0.1:{self.srv.getsockname()[1]}"
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                c, _ = self.srv.accept()
            except OSError:
                return
            self.conns.append(c)
            if self.reply is not None:
                c.sendall(self.reply)

    def close(self):
        for c in self.conns:
            c.close()
        self.srv.close()


@pytest.fixture
def short(monkeypatch):
    monkeypatch.setenv("PDR_SCHEDULER_TIMEOUT_S", "1")
    monkeypatch.setenv("PDR_WORKER_WAIT_S", "1")


def _study(address, tmp_path, capsys):
    t0 = time.perf_counter()
    code = main(["study", str(WALK), "--scheduler", address, "--out", str(tmp_path / "out")])
    elapsed = time.perf_counter() - t0
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("error: --scheduler "), err
    assert "Traceback" not in err[0] and elapsed < 30.0
    return err[0]


def test_the_address_is_checked_and_credentials_never_echoed():
    for bad in ("tcp://me:s3cret@127.0.0.1:8786", "tls://:s3cret@h:1"):
        with pytest.raises(ConfigError, match=r"\*\*\*@.*expected an address without credentials") as e:
            check_scheduler(bad)
        assert "s3cret" not in str(e.value)
    for bad in ("tcp://h:1?x=1", "tcp://h:1#f", "tcp://h\x1b:1"):
        with pytest.raises(ConfigError, match="expected a Dask scheduler address"):
            check_scheduler(bad)


def test_limits_come_from_the_environment(monkeypatch):
    monkeypatch.setenv("PDR_TASK_TIMEOUT_S", "12.5")
    assert ClusterLimits.from_env().task_s == 12.5
    monkeypatch.setenv("PDR_TASK_TIMEOUT_S", "never")
    with pytest.raises(ConfigError, match="PDR_TASK_TIMEOUT_S: expected seconds"):
        ClusterLimits.from_env()


@pytest.mark.parametrize(("reply", "said"), [
    (None, "accepts the connection but sends no Dask handshake within 1 s"),
    (b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n", "does not speak Dask's protocol"),
    (struct.pack("Q", 2**62) + b"x" * 64, "does not speak Dask's protocol"),  # Dask would allocate 4 EiB
    (struct.pack("Q", 24) + struct.pack("QQ", 50, 1) + b"x" * 8, "does not speak Dask's protocol"),
])
def test_a_peer_that_is_no_dask_scheduler(reply, said, short):
    peer = _Peer(reply)
    try:
        t0 = time.perf_counter()
        with pytest.raises(ClusterError, match=said):
            probe_scheduler(peer.address, 1.0)
        assert time.perf_counter() - t0 < 3.0
    finally:
        peer.close()


def test_study_on_a_silent_port_and_a_closed_one(short, tmp_path, capsys):
    pytest.importorskip("distributed")
    peer = _Peer(None)
    try:
        err = _study(peer.address, tmp_path, capsys)
        assert "sends no Dask handshake within 1 s (PDR_SCHEDULER_TIMEOUT_S)" in err
    finally:
        peer.close()
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()  # nothing listens there now
    assert "expected a Dask scheduler, found none" in _study(f"tcp://127.0.0.1:{port}", tmp_path, capsys)


def test_study_tls_without_certificates_and_credentials(short, tmp_path, capsys):
    pytest.importorskip("distributed")
    assert "expected Dask's TLS settings" in _study("tls://127.0.0.1:8786", tmp_path, capsys)
    err = _study("tcp://user:hunter2@127.0.0.1:8786", tmp_path, capsys)
    assert "hunter2" not in err and "without credentials" in err


def test_a_scheduler_with_no_worker(short, tmp_path, capsys):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=0, processes=True, dashboard_address=None) as lc:
        err = _study(lc.scheduler_address, tmp_path, capsys)
    assert "found a scheduler with none after 1 s (PDR_WORKER_WAIT_S)" in err


def test_a_worker_killed_under_its_task_is_retried_then_reported_and_a_stuck_task_timed_out(monkeypatch):
    distributed = pytest.importorskip("distributed")
    import dask

    monkeypatch.setenv("PDR_WORKER_WAIT_S", "20")
    t0 = time.perf_counter()
    # os._exit(3) ends the worker process running it; Dask gives the task to a worker once more (1 failure
    # allowed), then calls it a KilledWorker
    with dask.config.set({"distributed.scheduler.allowed-failures": 1}), \
            distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as lc:
        out = run_tasks(os._exit, [3], scheduler=lc.scheduler_address)
        # and a task that never ends: the first-task timeout fails it (the worker is alive)
        monkeypatch.setenv("PDR_FIRST_TASK_TIMEOUT_S", "1")
        t1 = time.perf_counter()
        slow = run_tasks(time.sleep, [60], scheduler=lc.scheduler_address)
        assert time.perf_counter() - t1 < 15.0
    assert time.perf_counter() - t0 < 30.0
    assert not out[0].ok and isinstance(out[0].error, ClusterError)
    assert "cluster task failed: KilledWorker" in str(out[0].error) and "\n" not in str(out[0].error)
    assert not slow[0].ok and "no result from the cluster for 1 s (PDR_FIRST_TASK_TIMEOUT_S)" in str(slow[0].error)


def test_every_worker_lost_and_none_back_in_time(monkeypatch):
    distributed = pytest.importorskip("distributed")
    import dask

    monkeypatch.setenv("PDR_WORKER_WAIT_S", "0.3")  # the nanny's restart takes longer
    t0 = time.perf_counter()
    with dask.config.set({"distributed.scheduler.allowed-failures": 10}), \
            distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as lc:
        out = run_tasks(os._exit, [3, 4], scheduler=lc.scheduler_address)
    assert time.perf_counter() - t0 < 30.0
    assert all(not o.ok for o in out)
    assert "every worker of the cluster was lost and none joined within 0.3 s" in str(out[0].error)
