"""Corruptions of real and fixture recordings for the property tests (and bench/fuzz_readers.py).

Each case writes a corrupted copy of one source and reads it with
``read_trace`` (format detected from the content): the reader must either
succeed (with warnings) or raise ``TraceError``; anything else is a bug.
"""

from __future__ import annotations

import random
import re
import shutil
import zipfile
from pathlib import Path

from _io_helpers import ms_text

FIX = Path(__file__).parent / "fixtures" / "io"
OPS = ("truncate", "shuffle", "nan", "garbage", "units", "delete_line", "dup_line")
_NUM = re.compile(rb"-?\d+\.\d+(?:[eE][-+]?\d+)?")


def sources(shared: Path | None) -> dict[str, tuple[str, bytes | Path]]:
    """name -> (kind, content): 'file' (bytes), 'dir' (folder Path), 'zip' (zip Path), 'zipbytes' (zip bytes)."""
    out: dict[str, tuple[str, bytes | Path]] = {
        "ms_synthetic": ("file", ms_text(60).encode()),
        "ipin_counter": ("file", (FIX / "ipin_counter.txt").read_bytes()),
        "ipin_nocounter": ("file", (FIX / "ipin_nocounter.txt").read_bytes()),
        "sl_android": ("dir", FIX / "sl_android"),
        "sl_ios": ("zip", FIX / "sl_ios.zip"),
        "sl_ios_nogravity": ("zip", FIX / "sl_ios_nogravity.zip"),
    }
    import tempfile

    from pdr.io import read_trace, write_trace

    with tempfile.TemporaryDirectory() as d:
        zp = write_trace(read_trace(FIX / "ipin_counter.txt"), Path(d) / "n.pdr.zip")
        out["native"] = ("zipbytes", zp.read_bytes())
    if shared is not None and shared.is_dir():
        ms = shared / "ms-site1-f1" / "site1" / "F1" / "path_data_files" / "5dd9e7aac5b77e0006b1732b.txt"
        if ms.is_file():
            lines = ms.read_bytes().split(b"\n")
            out["ms_real"] = ("file", b"\n".join(lines[:600]) + b"\n")
        ox = shared / "oxford-step-counter" / "validation" / "user1_hand_1506421989895.csv"
        if ox.is_file():
            out["oxford_real"] = ("file", b"\n".join(ox.read_bytes().split(b"\n")[:400]) + b"\n")
    return out


def corrupt(data: bytes, op: str, rnd: random.Random) -> bytes:
    """One corruption of a text file's bytes."""
    if not data:
        return data
    lines = data.split(b"\n")
    if op == "truncate":
        return data[: rnd.randrange(len(data))]
    if op == "shuffle":
        k = rnd.randrange(len(lines))
        j = min(len(lines), k + rnd.randint(2, 50))
        seg = lines[k:j]
        rnd.shuffle(seg)
        return b"\n".join(lines[:k] + seg + lines[j:])
    if op == "nan":
        i = rnd.randrange(len(lines))
        lines[i] = _NUM.sub(lambda m: rnd.choice([b"NaN", b"nan", b"inf", b"-inf", m.group(0)]), lines[i], count=2)
        return b"\n".join(lines)
    if op == "garbage":
        pos = rnd.randrange(len(data))
        junk = bytes(rnd.randrange(256) for _ in range(rnd.randint(1, 12)))
        return data[:pos] + junk + data[pos + rnd.randint(0, 3):]
    if op == "units":
        scale = rnd.choice([1000.0, 0.01, 1 / 9.80665, 57.3])
        lo = rnd.randrange(len(lines))
        hi = min(len(lines), lo + rnd.randint(1, len(lines)))
        for i in range(lo, hi):
            lines[i] = _NUM.sub(lambda m: repr(float(m.group(0)) * scale).encode(), lines[i])
        return b"\n".join(lines)
    if op == "delete_line":
        del lines[rnd.randrange(len(lines))]
        return b"\n".join(lines)
    if op == "dup_line":
        i = rnd.randrange(len(lines))
        lines.insert(i, lines[i])
        return b"\n".join(lines)
    raise ValueError(op)


def make_case(src: tuple[str, bytes | Path], op: str, seed: int, where: Path) -> Path:
    """Write one corrupted copy under ``where``; returns the path to read."""
    rnd = random.Random(seed)
    kind, content = src
    if kind == "file":
        p = where / "trace.txt"
        p.write_bytes(corrupt(content, op, rnd))
        return p
    if kind == "dir":
        d = where / "rec"
        shutil.copytree(content, d)
        files = sorted(d.iterdir())
        f = rnd.choice(files)
        f.write_bytes(corrupt(f.read_bytes(), op, rnd))
        return d
    if kind == "zipbytes":
        src_zip = where / "src.zip"
        src_zip.write_bytes(content)
        content = src_zip
    with zipfile.ZipFile(content) as z:
        members = [(i, z.read(i)) for i in z.infolist()]
    p = where / "rec.zip"
    k = rnd.randrange(len(members))
    if op == "truncate" and rnd.random() < 0.3:  # a truncated archive
        tmp = where / "full.zip"
        with zipfile.ZipFile(tmp, "w") as z:
            for i, d in members:
                z.writestr(i, d)
        raw = tmp.read_bytes()
        p.write_bytes(raw[: rnd.randrange(len(raw))])
        return p
    with zipfile.ZipFile(p, "w") as z:
        for j, (i, d) in enumerate(members):
            z.writestr(i, corrupt(d, op, rnd) if j == k else d)
    return p
