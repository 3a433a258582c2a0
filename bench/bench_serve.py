"""``pdr serve`` as a real server process: update latency, CPU per phone-second, memory (issue 20 targets).

Input: a simulated walk (``maps/hall.geojson``, ``SimConfig(seed=1, duration_s=D)``), its
accelerometer (as ``totalacceleration``), gyroscope and magnetometer at 100 Hz, cut into Sensor
Logger push messages of 0.5 s (``tests/_push.py``), the same walk for every phone (its own
``deviceId``). The server is ``python -m pdr serve`` on 127.0.0.1, a process of its own; the client
(aiohttp) is this process.

(a) Latency, real time: one phone posts a message every 0.5 s (as the app does) while a WebSocket
    client on ``/live`` waits; latency = from just before the POST is sent to the arrival of the
    first WebSocket message whose session state counts that message's samples. The peer in the
    same run: the POST's own round trip (until its 200 arrives), the floor of any update. Median
    and P95 over ``--latency-s`` seconds (target: median <= 50 ms).
(b) CPU per phone-second: ``--phones`` phones each post ``--capacity-s`` seconds of messages as
    fast as the server takes them (four requests in flight; the hidden ``--max-samples-per-s``
    lifts the per-session rate cap), the server's CPU time (``/proc/PID/stat``, user + system)
    over the phone-seconds it took in; phones per core = 1 / that (target >= 20). Peer in the same
    run: the same messages through ``parse_push`` + ``Session.accept`` in this process (the server
    without HTTP).
(c) Memory: ``--memory-phones`` devices × ``--memory-s`` seconds (default 3 × 600 s of 100 Hz),
    pushed faster than real time; the server's RSS (``/proc/PID/status`` VmRSS) after the first
    10 % of the data and at the end; growth = the difference (target < 50 MB).

Run: /work/venv/bin/python bench/bench_serve.py [--latency-s 30] [--phones 20] [--capacity-s 60]
     [--memory-phones 3] [--memory-s 600]
Linux only (reads /proc).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from _push import compare_with_track, entries_from_trace, messages, serve_in_process  # noqa: E402


def walk_messages(duration_s: float) -> list[dict]:
    """The simulated walk's push messages (0.5 s batches), for device ``phone-0``."""
    from pdr.floorplan import load_floorplan
    from pdr.simulate import SimConfig, simulate_walk

    tr = simulate_walk(load_floorplan(ROOT / "maps" / "hall.geojson"), SimConfig(seed=1, duration_s=duration_s))
    return messages(entries_from_trace(tr), 0.5, session_id="bench", device_id="phone-0")


def bodies(msgs: list[dict], phone: int) -> list[bytes]:
    """The messages as one phone's request bodies."""
    return [json.dumps({**m, "deviceId": f"phone-{phone}"}).encode() for m in msgs]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """``python -m pdr serve`` in its own process."""

    def __init__(self, *extra: str) -> None:
        self.port = _free_port()
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        self.proc = subprocess.Popen([sys.executable, "-m", "pdr", "serve", "--port", str(self.port), *extra],
                                     env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        self.url = f"http://127.0.0.1:{self.port}"
        for _ in range(300):
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=0.1):
                    return
            except OSError:
                time.sleep(0.05)
        raise RuntimeError("pdr serve did not start: " + self.proc.stderr.read(2000).decode())

    def cpu_s(self) -> float:
        f = Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")

    def rss_mb(self) -> float:
        for line in Path(f"/proc/{self.proc.pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
        return float("nan")

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()


async def latency(msgs: list[dict], seconds: float) -> tuple[list[float], list[float]]:
    """(a): per message, push-to-WebSocket latency and the POST's round trip, s."""
    import aiohttp

    srv = Server()
    lat, rtt = [], []
    try:
        async with aiohttp.ClientSession() as http:
            ws = await http.ws_connect(srv.url + "/live")
            await ws.receive(timeout=5.0)  # the first (empty) state
            sent_samples = 0
            # warm up: compile the step in the server before timing (a phone's first second)
            for body in bodies(msgs[:2], 0):
                async with http.post(srv.url + "/push", data=body) as r:
                    await r.read()
                sent_samples += len(json.loads(body)["payload"])
            await asyncio.sleep(0.3)
            while True:  # drain
                try:
                    await ws.receive(timeout=0.2)
                except asyncio.TimeoutError:
                    break
            n = int(seconds / 0.5)
            loop = asyncio.get_running_loop()
            next_at = loop.time()
            for body in bodies(msgs[2:2 + n], 0):
                await asyncio.sleep(max(0.0, next_at - loop.time()))
                next_at += 0.5
                want = sent_samples + len(json.loads(body)["payload"])
                t0 = time.perf_counter()
                async with http.post(srv.url + "/push", data=body) as r:
                    await r.read()
                rtt.append(time.perf_counter() - t0)
                sent_samples = want
                while True:
                    m = json.loads((await ws.receive(timeout=5.0)).data)
                    if m["sessions"] and m["sessions"][0]["samples"] + m["sessions"][0]["dropped"] >= want:
                        lat.append(time.perf_counter() - t0)
                        break
            await ws.close()
    finally:
        srv.stop()
    return lat, rtt


async def _post_all(url: str, per_phone: list[list[bytes]], in_flight: int = 4) -> None:
    import aiohttp

    async with aiohttp.ClientSession() as http:
        queue = [b for group in zip(*per_phone, strict=True) for b in group]  # the phones interleaved in time
        it = iter(queue)

        async def worker() -> None:
            for body in it:
                async with http.post(url + "/push", data=body) as r:
                    await r.read()
                    if r.status != 200:
                        raise RuntimeError(f"push refused: {r.status} {(await r.text())[:200]}")

        await asyncio.gather(*(worker() for _ in range(in_flight)))


def capacity(msgs: list[dict], phones: int) -> float:
    """(b): the server's CPU seconds per phone-second."""
    srv = Server("--max-samples-per-s", "1e9")
    try:
        per_phone = [bodies(msgs, p) for p in range(phones)]
        asyncio.run(_post_all(srv.url, [bodies(msgs[:4], phones)], in_flight=1))  # the step loaded: not timed
        c0 = srv.cpu_s()
        asyncio.run(_post_all(srv.url, per_phone))
        cpu = srv.cpu_s() - c0
    finally:
        srv.stop()
    return cpu / (phones * len(msgs) * 0.5)


def capacity_in_process(msgs: list[dict], phones: int) -> float:
    """(b)'s peer: parse_push + Session.accept in this process, CPU seconds per phone-second."""
    from pdr.commands.serve import add_arguments, build_config
    from pdr.serve.push import parse_push
    from pdr.serve.session import Session, SessionLimits

    p = argparse.ArgumentParser()
    add_arguments(p)
    cfg = build_config(p.parse_args([]))
    per_phone = [bodies(msgs, k) for k in range(phones)]
    sessions = [Session(str(k), f"phone-{k}", "bench", cfg.recipe, cfg.pipeline,
                        limits=SessionLimits(max_samples_per_s=1e9)) for k in range(phones)]
    sessions[0].accept(parse_push(per_phone[0][0]))  # the compiled step loaded
    c0 = time.process_time()
    for i in range(len(msgs)):
        for k in range(phones):
            if k == 0 and i == 0:
                continue
            sessions[k].accept(parse_push(per_phone[k][i]))
    return (time.process_time() - c0) / (phones * len(msgs) * 0.5)


def memory(msgs: list[dict], phones: int) -> tuple[float, float]:
    """(c): the server's RSS (MB) after 10 % of the data and at the end."""
    srv = Server("--max-samples-per-s", "1e9")
    try:
        per_phone = [bodies(msgs, p) for p in range(phones)]
        k = len(msgs) // 10
        asyncio.run(_post_all(srv.url, [b[:k] for b in per_phone]))
        early = srv.rss_mb()
        asyncio.run(_post_all(srv.url, [b[k:] for b in per_phone]))
        late = srv.rss_mb()
    finally:
        srv.stop()
    return early, late


def record_cost(msgs: list[dict], tmp: Path) -> tuple[float, float, int]:
    """(d): ``--record``'s cost: CPU µs per sample appended and flushed once a second, and the assembly (s)."""
    import numpy as np

    from pdr.serve.record import Recorder
    from pdr.trace import ACC, GYRO, MAG

    names = {"totalacceleration": ACC, "gyroscope": GYRO, "magnetometer": MAG}
    batches = []
    for m in msgs:
        per: dict[str, list] = {}
        for e in m["payload"]:
            v = e["values"]
            per.setdefault(names[e["name"]], []).append((e["time"] / 1e9, v["x"], v["y"], v["z"]))
        batches.append({k: np.array(r) for k, r in per.items()})
    rec = Recorder(tmp / "bench-rec.pdr.zip", {"device": "bench"})
    rec.start(None)
    n = 0
    c0 = time.process_time()
    for i, b in enumerate(batches):
        for stream, a in b.items():
            rec.append(stream, a[:, 0], a[:, 1:])
            n += len(a)
        if i % 2:
            rec.flush()
    rec.flush()
    per_sample = (time.process_time() - c0) / n
    t0 = time.perf_counter()
    rec.close()
    return per_sample, time.perf_counter() - t0, n


def real_walks(n: int, tmp: Path) -> list[dict]:
    """(e): real walks (Microsoft site 1 F1) served in process against ``pdr track --causal-heading --carry hand``."""
    from pdr.commands.serve import add_arguments, build_config
    from pdr.io import read_trace
    from pdr.serve.session import SessionLimits

    folder = ROOT.parent / "shared" / "data" / "ms-site1-f1" / "site1" / "F1" / "path_data_files"
    walks = sorted(folder.glob("*.txt"))[:n]
    p = argparse.ArgumentParser()
    add_arguments(p)
    cfg = build_config(p.parse_args([]))
    cfg.limits = SessionLimits(max_samples_per_s=1e9)
    out = []
    for i, w in enumerate(walks):
        d = tmp / f"w{i}"
        d.mkdir()
        s, rec = serve_in_process(messages(entries_from_trace(read_trace(w), epoch_s=0.0), 0.5), cfg, d)
        out.append(compare_with_track(s, rec, d / "t.json"))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--latency-s", type=float, default=30.0)
    ap.add_argument("--phones", type=int, default=20)
    ap.add_argument("--capacity-s", type=float, default=60.0)
    ap.add_argument("--memory-phones", type=int, default=3)
    ap.add_argument("--memory-s", type=float, default=600.0)
    ap.add_argument("--real", type=int, default=30, help="(e) real walks to compare (0: none)")
    a = ap.parse_args()
    print(f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f} on {os.cpu_count()} cores")
    long = walk_messages(max(a.memory_s, a.capacity_s, a.latency_s + 2.0))
    lat, rtt = asyncio.run(latency(long, a.latency_s))
    q = statistics.quantiles
    print(f"(a) latency push -> WebSocket over {len(lat)} pushes at 100 Hz, 0.5 s batches: median "
          f"{statistics.median(lat) * 1e3:.1f} ms, P95 {q(lat, n=20)[-1] * 1e3:.1f} ms; the POST's round trip: "
          f"median {statistics.median(rtt) * 1e3:.1f} ms, P95 {q(rtt, n=20)[-1] * 1e3:.1f} ms (target median <= 50 ms)")
    cap_msgs = long[:int(a.capacity_s / 0.5)]
    per = capacity(cap_msgs, a.phones)
    peer = capacity_in_process(cap_msgs, a.phones)
    print(f"(b) {a.phones} phones x {a.capacity_s:g} s: server CPU {per * 1e3:.2f} ms per phone-second -> "
          f"{1.0 / per:.0f} phones at 100 Hz per core (target >= 20); without HTTP (parse + session, in process): "
          f"{peer * 1e3:.2f} ms per phone-second, HTTP and JSON out {per / peer:.2f}x of it")
    mem_msgs = long[:int(a.memory_s / 0.5)]
    early, late = memory(mem_msgs, a.memory_phones)
    print(f"(c) {a.memory_phones} devices x {a.memory_s:g} s of 100 Hz: server RSS {early:.1f} MB after 10 %, "
          f"{late:.1f} MB at the end: growth {late - early:.1f} MB (target < 50 MB)")
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        us, assemble_s, n = record_cost(mem_msgs, Path(tmp))
    print(f"(d) --record, one session of {a.memory_s:g} s ({n} samples): {us * 1e6:.2f} µs CPU per sample appended "
          f"and flushed each second; the recording assembled at the end in {assemble_s:.2f} s")
    if a.real:
        import contextlib
        import io

        with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stderr(io.StringIO()):
            r = real_walks(a.real, Path(tmp))
        if r:
            same = sum(c["served"] == c["batch"] == c["matched"] for c in r)
            print(f"(e) {len(r)} real walks (ms-site1-f1, 50 Hz): served steps = pdr track --causal-heading steps in "
                  f"{same}; {sum(c['served'] for c in r)} served, {sum(c['batch'] for c in r)} batch, "
                  f"{sum(c['matched'] for c in r)} within 0.1 s; largest time difference "
                  f"{max(c['max_dt_s'] for c in r) * 1e3:.3f} ms, largest position difference "
                  f"{max(c['max_dxy_m'] for c in r):.2e} m")


if __name__ == "__main__":
    main()
