"""``pdr serve``: phones push their sensors live (Sensor Logger HTTP push); the walk on a live page.

The phone (Sensor Logger: Settings → Data streaming → HTTP push) posts to ``http://HOST:PORT/push``;
the page is at ``http://HOST:PORT/``. Binds 127.0.0.1 by default; another address needs ``--token``.
docs/serve.md has the messages, the limits and the record file. Needs the ``serve`` extra
(``pip install 'pdr[serve]'``, aiohttp).
"""

from __future__ import annotations

import argparse
import ipaddress
import math
import sys

from pdr.commands._common import say
from pdr.errors import ConfigError

__all__ = ["HELP", "add_arguments", "run", "build_config", "is_local_host"]

HELP = "phones push live (Sensor Logger HTTP push): heading, steps and track on a live page at /"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``pdr serve``."""
    p.formatter_class = argparse.RawDescriptionHelpFormatter
    p.epilog = (
        "the phone: Sensor Logger → Settings → Data streaming → HTTP push, URL http://HOST:PORT/push\n"
        "(with ?token=T when --token is set), batch period 0.5 s; start a recording on the phone.\n"
        "an iPhone without 'Standardise Units & Frames': add &platform=ios (or ?platform=ios) to the URL."
    )
    p.add_argument("--map", metavar="PLAN", help="floor plan: headings 'grid', the track on the plan")
    p.add_argument("--level", metavar="L", help="level of a multi-level plan (id, name or ordinal)")
    p.add_argument("--start", metavar="X,Y", help="start point, map metres (default 0,0)")
    p.add_argument("--lat", type=float, metavar="DEG", help="latitude of the place (with --lon): headings 'true'")
    p.add_argument("--lon", type=float, metavar="DEG", help="longitude of the place, east positive")
    p.add_argument("--date", metavar="YYYY-MM-DD", help="date of the magnetic model (default: the phone's first sample)")
    p.add_argument("--calibration", metavar="CAL.json", help="magnetometer calibration (pdr calibrate), applied to "
                   "the phone's uncalibrated magnetometer")
    p.add_argument("--profile", metavar="P.json", help="the walker's stride profile (pdr profile): stride, holding "
                   "offset and the phone's gyro yaw bias and scale, as pdr track --profile takes them")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1: this machine "
                   "only; another needs --token)")
    p.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    p.add_argument("--record", metavar="FILE.pdr.zip", help="write every accepted sample, one recording per "
                   "session: FILE-<session>.pdr.zip (pdr track/evaluate/replay read it)")
    p.add_argument("--token", metavar="T", help="a secret the phone and the page must give (Authorization: "
                   "Bearer T, or ?token=T); required when --host is not a loopback address")
    p.add_argument("--no-match", action="store_true", help="with --map: dead reckoning on the plan, no particle "
                   "filter")
    p.add_argument("--max-samples-per-s", type=float, default=None, help=argparse.SUPPRESS)  # bench: faster than real time
    p.set_defaults(reorder_window_s=0.05, device_profile=None)


def is_local_host(host: str) -> bool:
    """Whether ``host`` is a loopback address (or ``localhost``)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _start(args: argparse.Namespace, plan) -> tuple[float, float]:  # noqa: ANN001
    if args.start is None:
        return 0.0, 0.0
    try:
        x, y = (float(v) for v in args.start.split(","))
    except ValueError:
        raise ConfigError(f"--start: expected two numbers 'X,Y', found {args.start!r}") from None
    if plan is not None and not bool(plan.contains_xy(x, y)):
        b = plan.bounds
        raise ConfigError(f"--start {x:g},{y:g}: expected a point in the walkable area of the plan (bounds x "
                          f"{b[0]:.1f}..{b[2]:.1f}, y {b[1]:.1f}..{b[3]:.1f} m), found it outside")
    return x, y


def build_config(args: argparse.Namespace, err=None):  # noqa: ANN001, ANN201
    """The :class:`pdr.serve.app.ServeConfig` of the options (ConfigError, OSError: exit 2)."""
    from pdr.commands._provider import provider_recipe
    from pdr.pipeline.config import PipelineConfig
    from pdr.serve.app import ServeConfig
    from pdr.serve.session import SessionLimits

    if not is_local_host(args.host) and not args.token:
        raise ConfigError(f"--host {args.host}: expected --token T with a non-loopback address (anyone on the "
                          "network could push or watch), found no --token")
    if args.token is not None and not (8 <= len(args.token) <= 256 and args.token.isprintable()
                                       and " " not in args.token):
        raise ConfigError("--token: expected 8..256 printable characters without spaces, found "
                          f"{len(args.token)} characters")
    if not (0 <= args.port <= 65535):
        raise ConfigError(f"--port: expected 0..65535, found {args.port}")
    if args.record and not args.record.endswith(".pdr.zip"):
        raise ConfigError(f"--record {args.record}: expected a name ending .pdr.zip")
    if args.record:  # its folder now, not a 500 at each session's first sample
        from pathlib import Path

        try:
            Path(args.record).parent.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise ConfigError(f"--record {args.record}: expected a folder that is or can be made, found it cannot "
                              f"({e.strerror or e})") from None
    recipe = provider_recipe(args, err or sys.stderr, "pdr serve")
    limits = SessionLimits()
    rate = getattr(args, "max_samples_per_s", None)
    if rate is not None:
        if not (math.isfinite(rate) and rate > 0):
            raise ConfigError(f"--max-samples-per-s: expected a positive number, found {rate:g}")
        limits = SessionLimits(max_samples_per_s=rate)
    from pdr.commands._batch import load_profile

    return ServeConfig(limits=limits, recipe=recipe, pipeline=PipelineConfig(), plan=recipe.floorplan, level=args.level,
                       start_xy_m=_start(args, recipe.floorplan), token=args.token, record=args.record,
                       match=not args.no_match, start_known=args.start is not None,
                       profile=load_profile(getattr(args, "profile", None)))


#: addresses of the documentation ranges (RFC 5737, RFC 3849): a UDP socket "connected" to one picks the
#: interface that routes there without sending anything
_PROBE_V4, _PROBE_V6 = ("192.0.2.1", 9), ("2001:db8::1", 9)


def lan_address(ipv6: bool = False) -> str | None:
    """The address of this machine on its network (the interface of the default route), or None (loopback only, no route)."""
    import ipaddress
    import socket

    try:
        with socket.socket(socket.AF_INET6 if ipv6 else socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.connect(_PROBE_V6 if ipv6 else _PROBE_V4)
            addr = sock.getsockname()[0].split("%")[0]  # no scope id: it is this machine's, not the phone's
        ip = ipaddress.ip_address(addr)
    except (OSError, ValueError):
        pass
    else:
        if not (ip.is_loopback or ip.is_unspecified or ip.is_link_local):  # fe80::/10: no use in a URL for a phone
            return addr
    try:  # a machine with no default route: its name's address, when that is not the loopback
        addr = socket.gethostbyname(socket.gethostname())
        ip = ipaddress.ip_address(addr)
    except (OSError, ValueError):
        return None
    return None if ip.is_loopback or ip.is_unspecified or ipv6 else addr


#: shown in the URL where no address of this machine on the phone's network is found
NO_ADDRESS = "THIS-MACHINES-ADDRESS"


def _all_interfaces(host: str) -> bool:
    """``host`` is an unspecified address (``0.0.0.0``, ``::``, ``::0``...): the server listens on every interface."""
    import ipaddress

    try:
        return ipaddress.ip_address(host).is_unspecified
    except ValueError:
        return False


def _push_url(host: str, port: int, token: str | None) -> str:
    """The URL the phone posts to: for all interfaces this machine's address on its network (the default route's)."""
    shown = host
    if _all_interfaces(host):
        shown = lan_address(ipv6=":" in host) or NO_ADDRESS
    if ":" in shown:
        shown = f"[{shown}]"
    return f"http://{shown}:{port}/push" + (f"?token={token}" if token else "")


def run(args: argparse.Namespace) -> int:
    """Serve until Ctrl-C; the recordings assembled at the end."""
    try:
        import aiohttp  # noqa: F401
    except ImportError:
        say("pdr serve: needs aiohttp, which is not installed: pip install 'pdr[serve]'")
        return 2
    from aiohttp import web

    from pdr.serve.app import HUB_KEY, make_app

    cfg = build_config(args)
    if cfg.record:
        from pdr.serve.record import recover

        for p in recover(cfg.record):
            say(f"pdr serve: {p}: assembled from the samples a stopped server left")
    app = make_app(cfg)
    url = _push_url(args.host, args.port, args.token)
    say(f"pdr serve: the phone's push URL (Sensor Logger → Settings → Data streaming → HTTP push): {url}")
    if _all_interfaces(args.host) and url.startswith(f"http://{NO_ADDRESS}:"):
        say(f"pdr serve: no address of this machine on a network was found: put its address (ip addr, ipconfig) "
            f"in place of {NO_ADDRESS}")
    elif _all_interfaces(args.host):
        say("pdr serve: that address is the one of the interface of this machine's default route (behind a VPN, "
            "another of its addresses may be the one the phone reaches: ip addr, ipconfig)")
    elif is_local_host(args.host):
        say("pdr serve: listening on this machine only (a phone on the network: --host 0.0.0.0 --token T)")
    say(f"pdr serve: the live page: {url[:-len('/push')] if not args.token else url.split('/push')[0]}/"
        + (f"?token={args.token}" if args.token else ""))
    try:
        web.run_app(app, host=args.host, port=args.port, print=None, handle_signals=True)
    except OSError as e:
        raise ConfigError(f"--host {args.host} --port {args.port}: cannot listen there ({e.strerror or e})") from None
    for p in app[HUB_KEY].ended:
        say(f"pdr serve: wrote {p}")
    for why in app[HUB_KEY].failed:
        say(f"pdr serve: could not write {why}")
    return 0
