"""Decompression bombs: every zip pdr reads is refused before it is inflated, or while, past a limit.

The bombs are made here: a member of 64 MB of zeros deflates to about 64 kB (1000×), written in
chunks so that neither making nor reading one holds it in memory. A lying directory (a member
declaring another size than it inflates to) is made by editing the central directory's size.
"""

from __future__ import annotations

import io
import json
import struct
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest

from pdr.archive import SafeZip, ZipLimits
from pdr.errors import ConfigError, FloorPlanError, PdrInputError, TraceError
from pdr.floorplan import load_floorplan
from pdr.io import read_trace
from pdr.resources import maps_dir, traces_dir

FIX = Path(__file__).parent / "fixtures" / "io"
BOMB_MB = 64
RATIO = r"\(\d+× its compressed size\), more than the limit of 200× per member; refused before inflating"
RAISE = "if the archive is trusted, raise the limit with the environment variable"


def _zeros(z: zipfile.ZipFile, name: str, mb: int = BOMB_MB) -> None:
    info = zipfile.ZipInfo(name, (2024, 5, 1, 10, 0, 0))
    info.compress_type = zipfile.ZIP_DEFLATED
    with z.open(info, "w") as f:
        chunk = bytes(1 << 20)
        for _ in range(mb):
            f.write(chunk)


def _rezip(src: Path, out: Path, bomb: str) -> Path:
    """``src`` member for member, deflated, but ``bomb`` (a member name) replaced by zeros."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zout:
        names = zin.namelist()
        assert bomb in names, names
        for n in names:
            if n == bomb:
                _zeros(zout, n)
            else:
                zout.writestr(n, zin.read(n))
    return out


def _imdf_zip(out: Path) -> Path:
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for p in sorted((maps_dir() / "museum.imdf").iterdir()):
            z.write(p, f"museum/{p.name}")
    return out


def _declare(path: Path, member: str, size: int) -> Path:
    """A copy of ``path`` whose central directory lies: ``member`` declares ``size`` inflated bytes."""
    raw = bytearray(path.read_bytes())
    end = raw.rfind(b"PK\x05\x06")
    i = struct.unpack_from("<I", raw, end + 16)[0]  # the central directory's offset
    while raw[i : i + 4] == b"PK\x01\x02":
        n, m, k = struct.unpack_from("<HHH", raw, i + 28)
        if raw[i + 46 : i + 46 + n].decode() == member:
            struct.pack_into("<I", raw, i + 24, size)  # the uncompressed size
            out = path.with_name(f"lie{size}_{path.name}")
            out.write_bytes(bytes(raw))
            return out
        i += 46 + n + m + k
    raise AssertionError(f"{member} not in {path}")


@pytest.fixture(scope="module")
def bombs(tmp_path_factory) -> dict[str, tuple[Path, str]]:
    """reader -> (an archive with one bomb member, that member)."""
    d = tmp_path_factory.mktemp("bombs")
    sl = _rezip(FIX / "sl_ios.zip", d / "sl_bomb.zip", "2024-05-01_10-00-00/Gyroscope.csv")
    native = _rezip(traces_dir() / "hall_hand.pdr.zip", d / "bomb.pdr.zip", "gyroscope.csv")
    imdf = _rezip(_imdf_zip(d / "museum.zip"), d / "museum_bomb.imdf.zip", "museum/opening.geojson")
    return {"sensorlogger": (sl, "2024-05-01_10-00-00/Gyroscope.csv"), "pdr": (native, "gyroscope.csv"),
            "imdf": (imdf, "museum/opening.geojson")}


def _read(kind: str, path: Path):
    return load_floorplan(path) if kind == "imdf" else read_trace(path)


def _error(kind: str) -> type:
    return FloorPlanError if kind == "imdf" else TraceError


@pytest.mark.parametrize("kind", ["sensorlogger", "pdr", "imdf"])
def test_a_bomb_is_refused_before_inflating(bombs, kind) -> None:
    path, member = bombs[kind]
    assert path.stat().st_size < 2_000_000
    tracemalloc.start()
    try:
        with pytest.raises(_error(kind), match=rf"{path.name}: member '{member}' declares {BOMB_MB * 1.048576:.1f} MB "
                                               rf"inflated from \d+\.\d kB {RATIO} \(a decompression bomb\?\); {RAISE} "
                                               r"PDR_MAX_INFLATION_RATIO \(now 200\)"):
            _read(kind, path)
        assert tracemalloc.get_traced_memory()[1] < 20_000_000
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize("kind", ["sensorlogger", "pdr", "imdf"])
def test_a_huge_declared_size_is_refused(bombs, kind) -> None:
    path, member = bombs[kind]
    lie = _declare(path, member, 3_000_000_000)  # 3 GB, as the export that took 24 GB of memory
    with pytest.raises(_error(kind), match=rf"member '{member}' declares 3000\.0 MB inflated, more than the limit of "
                                           rf"2000 MB per archive; refused before inflating \(a decompression bomb\?\); "
                                           rf"{RAISE} PDR_MAX_INFLATED_MB \(now 2000\)"):
        _read(kind, lie)


@pytest.mark.parametrize("kind", ["sensorlogger", "pdr", "imdf"])
def test_a_lying_small_size_stops_inflating(bombs, kind) -> None:
    """A member declaring 1000 bytes is inflated to 1000 bytes at most, then refused."""
    path, member = bombs[kind]
    lie = _declare(path, member, 1000)
    tracemalloc.start()
    try:
        with pytest.raises(_error(kind), match=rf"member '{member}' cannot be inflated: BadZipFile: Bad CRC-32.*"
                                               r"\(its data do not match the archive's directory: a damaged or "
                                               r"crafted archive\)"):
            _read(kind, lie)
        assert tracemalloc.get_traced_memory()[1] < 20_000_000
    finally:
        tracemalloc.stop()


def test_the_limits_are_raised_by_environment_variables(bombs, monkeypatch) -> None:
    path, member = bombs["sensorlogger"]
    monkeypatch.setenv("PDR_MAX_INFLATION_RATIO", "5000")
    monkeypatch.setenv("PDR_MAX_INFLATED_MB", "10")
    with pytest.raises(TraceError, match=rf"member '{member}' declares 67\.1 MB inflated, more than the limit of 10 MB "
                                         rf"per archive; .* PDR_MAX_INFLATED_MB \(now 10\)"):
        read_trace(path)
    monkeypatch.setenv("PDR_MAX_INFLATED_MB", "100")  # now it is inflated, and is not a CSV
    with pytest.raises(TraceError, match="Gyroscope.csv"):
        read_trace(path)
    monkeypatch.setenv("PDR_MAX_ZIP_MEMBERS", "5")
    with pytest.raises(TraceError, match=r"sl_ios\.zip: the archive lists 9 members, more than the limit of 5; refused "
                                         rf"before reading its directory; {RAISE} PDR_MAX_ZIP_MEMBERS \(now 5\)"):
        read_trace(FIX / "sl_ios.zip")
    monkeypatch.setenv("PDR_MAX_ZIP_MEMBERS", "many")
    with pytest.raises(ConfigError, match=r"PDR_MAX_ZIP_MEMBERS='many': expected a whole number > 0 \(members per "
                                          r"archive\), found 'many'"):
        ZipLimits.from_env()
    with pytest.raises(PdrInputError, match=r"PDR_MAX_ZIP_MEMBERS='many'"):
        read_trace(FIX / "sl_ios.zip")
    assert ZipLimits.from_env({"PDR_MAX_INFLATED_MB": "", "PDR_MAX_INFLATION_RATIO": "1e3"}) == ZipLimits(max_ratio=1000.0)
    for bad in ("0", "-1", "inf", "nan"):
        with pytest.raises(ConfigError, match="expected a number > 0"):
            ZipLimits.from_env({"PDR_MAX_INFLATED_MB": bad})


def test_normal_archives_still_read(tmp_path) -> None:
    assert len(read_trace(FIX / "sl_ios.zip").sensors) >= 5
    for p in sorted(traces_dir().glob("*.pdr.zip")):
        assert read_trace(p).truth is not None
    assert load_floorplan(_imdf_zip(tmp_path / "m.zip")).levels == ("G", "1")


def test_inflating_stops_past_the_declared_size(tmp_path) -> None:
    """Should zipfile hand out more than a member declares, the reader stops at the declared size."""
    p = tmp_path / "a.zip"
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("a.csv", b"t\n1\n")
    with SafeZip(p, TraceError) as sz:
        sz.zip.open = lambda info: io.BytesIO(bytes(5_000_000))  # type: ignore[method-assign]
        with pytest.raises(TraceError, match=r"a\.zip: member 'a\.csv' inflates to more than the 4 bytes the archive's "
                                             r"directory declares \(a damaged or crafted archive\); stopped inflating "
                                             r"after 5 bytes"):
            sz.read("a.csv")


def test_the_budget_counts_every_member_read(tmp_path) -> None:
    p = tmp_path / "two.zip"
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("a", bytes(30_000))
        z.writestr("b", bytes(30_000))
    lim = ZipLimits(max_inflated_mb=0.05)
    with SafeZip(p, TraceError, lim) as sz:
        with pytest.raises(TraceError, match=r"the members to read declare 60\.0 kB inflated in all, more than the "
                                             r"limit of 0\.05 MB per archive"):
            sz.check(["a", "b"])
        assert len(sz.read("a")) == 30_000
        with pytest.raises(TraceError, match=r"member 'b': the members read so far and this one declare 60\.0 kB "
                                             r"inflated in all, more than the limit of 0\.05 MB"):
            sz.read("b")


def test_a_cache_header_declaring_a_huge_array_is_not_allocated(tmp_path) -> None:
    """A .npy header may claim any shape: the cache is used only when its bytes are in the member."""
    from pdr.io import write_trace

    src = write_trace(read_trace(traces_dir() / "office_hand_raw.pdr.zip"), tmp_path / "c.pdr.zip")
    out = tmp_path / "huge_header.pdr.zip"
    rows = 10**9
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(out, "w") as zout:
        meta = json.loads(zin.read("metadata.json"))
        meta["streams"]["gyroscope"]["rows"] = rows
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "metadata.json":
                data = json.dumps(meta).encode()
            elif info.filename == "cache/gyroscope.npy":
                bio = io.BytesIO()
                np.lib.format.write_array_header_1_0(bio, {"descr": "<f8", "fortran_order": False,
                                                           "shape": (rows, 4)})
                data = bio.getvalue() + data[128:]
            zout.writestr(info, data)
    tracemalloc.start()
    try:
        tr = read_trace(out)  # the CSV is read instead
        assert tracemalloc.get_traced_memory()[1] < 200_000_000
    finally:
        tracemalloc.stop()
    assert len(tr.sensors["gyroscope"]) == len(read_trace(src).sensors["gyroscope"])
