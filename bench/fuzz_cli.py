"""Hostile-input property run of the CLI under a memory and a time limit (issue 13, Targets).

Every example takes one input kind (a Microsoft walk, the IPIN / Sensor Logger
/ Oxford recordings, a shipped ``.pdr.zip``, a plan GeoJSON, an IMDF folder, a
calibration JSON, a stride profile), makes one hostile variant of it (numbers
replaced by NaN / Infinity / 1e308 / -1e308 / 10**400 / 0 / -1, values by wrong
types, lines deleted / duplicated / swapped, bytes flipped, truncation, deep
nesting, huge counts) and runs the matching command (``pdr info``, ``pdr
track``, ``pdr evaluate --budget``, ``pdr map``, ``pdr track --calibration``, ``pdr track --profile``) as
``python -m pdr ...`` in a subprocess limited to 2 GB of address space and 60 s.
An exit other than 0 or 2, a timeout or a memory error is a finding: its input
and stderr are saved under ``/tmp/pdr_fuzz_findings/``.

Examples are derandomised: example ``i`` of seed ``S`` is always the same file.

Usage: ``python bench/fuzz_cli.py [--examples N] [--seed S] [--jobs J]``
(default 1000 examples, seed 0, 2 jobs). Prints a table per input kind and
exits 1 when there is any finding.
"""

from __future__ import annotations

import argparse
import collections
import io
import json
import random
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
import zipfile
import zlib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIX = ROOT / "tests" / "fixtures" / "io"
SHARED = Path("/work/shared/data")
FINDINGS = Path("/tmp/pdr_fuzz_findings")
MEM_LIMIT = 2 * 1024**3
TIMEOUT_S = 60.0

HOSTILE_NUMBERS = ["NaN", "Infinity", "-Infinity", "1e308", "-1e308", "1" + "0" * 400, "0", "-1", "1e-320"]
HOSTILE_VALUES: list[object] = ["north", "", None, True, [], {}, [1, 2], {"a": 1}, -1, 0]
NUM_RE = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


# --------------------------------------------------------------------------- sources
@dataclass
class Source:
    kind: str  # input kind, as reported
    form: str  # 'text' | 'json' | 'zip' | 'dir'
    path: Path  # the original (file, zip or folder)
    suffix: str  # name ending of the variant (a reader may go by it)
    command: str  # 'info' | 'track' | 'map' | 'calibration' | 'profile'


def _ms_walk(work: Path, n_lines: int = 2000, name: str = "ms_walk.txt") -> Path | None:
    """The first ``n_lines`` of the first ms-site1-f1 walk (2,000: one waypoint; 6,000: three, so that a score exists)."""
    d = SHARED / "ms-site1-f1" / "site1" / "F1" / "path_data_files"
    files = sorted(d.glob("*.txt")) if d.is_dir() else []
    if not files:
        return None
    lines = files[0].read_bytes().split(b"\n")
    out = work / name
    out.write_bytes(b"\n".join(lines[:n_lines]) + b"\n")
    return out


def _oxford(work: Path) -> Path | None:
    d = SHARED / "oxford-step-counter" / "validation"
    files = sorted(d.glob("*.csv")) if d.is_dir() else []
    if not files:
        return None
    out = work / files[0].name
    out.write_bytes(b"\n".join(files[0].read_bytes().split(b"\n")[:1500]) + b"\n")
    return out


def _pdr(*args: str, cwd: Path) -> None:
    subprocess.run(
        [sys.executable, "-m", "pdr", *args], cwd=cwd, check=True, capture_output=True, timeout=120
    )


def build_sources(work: Path) -> list[Source]:
    """The originals, copied or made in ``work``."""
    work.mkdir(parents=True, exist_ok=True)
    src: list[Source] = []
    ms = _ms_walk(work)
    if ms is None:  # no shared data: the IPIN fixture stands in for a text walk
        from_fix = work / "ms_walk.txt"
        shutil.copy(FIX / "ipin_counter.txt", from_fix)
        ms = from_fix
    for cmd in ("info", "track"):
        src.append(Source("microsoft", "text", ms, ".txt", cmd))
        src.append(Source("ipin", "text", FIX / "ipin_counter.txt", ".txt", cmd))
        src.append(Source("ipin_nocounter", "text", FIX / "ipin_nocounter.txt", ".txt", cmd))
        src.append(Source("sensorlogger_dir", "dir", FIX / "sl_android", "", cmd))
        src.append(Source("sensorlogger_zip", "zip", FIX / "sl_ios.zip", ".zip", cmd))
        src.append(Source("pdr_zip", "zip", ROOT / "traces" / "hall_hand.pdr.zip", ".pdr.zip", cmd))
    # recordings with truth, also scored (and their error split): the evaluation protocol meets them too
    src.append(Source("microsoft", "text", _ms_walk(work, 6000, "ms_walk_scored.txt") or ms, ".txt", "evaluate"))
    src.append(Source("ipin", "text", FIX / "ipin_counter.txt", ".txt", "evaluate"))
    src.append(Source("pdr_zip", "zip", ROOT / "traces" / "hall_hand.pdr.zip", ".pdr.zip", "evaluate"))
    ox = _oxford(work)
    if ox is not None:
        src.append(Source("oxford", "text", ox, ".csv", "info"))
        src.append(Source("oxford", "text", ox, ".csv", "track"))
    src.append(Source("plan_geojson", "json", ROOT / "maps" / "office.geojson", ".geojson", "map"))
    src.append(Source("imdf_dir", "dir", ROOT / "maps" / "museum.imdf", ".imdf", "map"))
    cal = work / "cal.json"
    if not cal.is_file():
        _pdr(
            "calibrate",
            str(ROOT / "traces" / "office_hand_raw.pdr.zip"),
            "--t0",
            "1",
            "--t1",
            "18",
            "--out",
            str(cal),
            cwd=work,
        )
    src.append(Source("calibration", "json", cal, ".json", "calibration"))
    prof = work / "p.json"
    if not prof.is_file():
        _pdr("profile", str(ROOT / "traces" / "hall_hand.pdr.zip"), "--out", str(prof), cwd=work)
    src.append(Source("profile", "json", prof, ".json", "profile"))
    return src


# --------------------------------------------------------------------------- mutations
TEXT_OPS = [
    "number",
    "number_many",
    "delete_lines",
    "duplicate_lines",
    "swap_lines",
    "flip_bytes",
    "truncate",
    "huge_line_count",
    "garbage_line",
    "empty",
]
JSON_OPS = ["value", "value", "value_many", "delete_key", "deep_nesting", "huge_list", "big_int"] + TEXT_OPS


def mutate_text(data: bytes, op: str, rnd: random.Random) -> bytes:
    lines = data.split(b"\n")
    n = len(lines)
    if op in ("number", "number_many"):
        hits = list(NUM_RE.finditer(data))
        if not hits:
            return data + b"NaN\n"
        k = 1 if op == "number" else rnd.randint(2, 50)
        chosen = sorted(rnd.sample(hits, min(k, len(hits))), key=lambda m: m.start(), reverse=True)
        out = bytearray(data)
        for m in chosen:
            out[m.start() : m.end()] = rnd.choice(HOSTILE_NUMBERS).encode()
        return bytes(out)
    if op == "delete_lines":
        i = rnd.randrange(n)
        del lines[i : i + rnd.randint(1, 20)]
    elif op == "duplicate_lines":
        i = rnd.randrange(n)
        lines[i:i] = lines[i : i + rnd.randint(1, 20)] * rnd.randint(1, 5)
    elif op == "swap_lines":
        for _ in range(rnd.randint(1, 10)):
            i, j = rnd.randrange(n), rnd.randrange(n)
            lines[i], lines[j] = lines[j], lines[i]
    elif op == "flip_bytes":
        out = bytearray(data)
        for _ in range(rnd.randint(1, 30)):
            if out:
                out[rnd.randrange(len(out))] = rnd.randrange(256)
        return bytes(out)
    elif op == "truncate":
        return data[: rnd.randrange(max(1, len(data)))]
    elif op == "huge_line_count":
        i = rnd.randrange(n)
        lines[i:i] = [lines[i]] * rnd.choice([1000, 20000, 200000])
    elif op == "garbage_line":
        garbage = rnd.choice(
            [
                b"\x00" * 100,
                b"\xff\xfe\xfd",
                b",,,,,,,,",
                b"\t" * 50,
                b"a" * 100000,
                bytes(rnd.randrange(256) for _ in range(200)),
            ]
        )
        lines.insert(rnd.randrange(n + 1), garbage)
    elif op == "empty":
        return b""
    return b"\n".join(lines)


def _nodes(obj: object, path: tuple = ()) -> list[tuple]:
    out = [path]
    if isinstance(obj, dict):
        for k, v in obj.items():
            out += _nodes(v, path + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj[:50]):  # long lists (coordinates): their head is enough
            out += _nodes(v, path + (i,))
    return out


def _set(obj: object, path: tuple, value: object) -> object:
    if not path:
        return value
    parent = obj
    for p in path[:-1]:
        parent = parent[p]  # type: ignore[index]
    parent[path[-1]] = value  # type: ignore[index]
    return obj


BIG_INT_TOKEN = "__PDR_FUZZ_BIG__"


def mutate_json(data: bytes, op: str, rnd: random.Random) -> bytes:
    if op in TEXT_OPS:
        return mutate_text(data, op, rnd)
    try:
        obj = json.loads(data)
    except ValueError:
        return mutate_text(data, "number", rnd)
    paths = _nodes(obj)
    if op in ("value", "value_many", "big_int"):
        k = 1 if op != "value_many" else rnd.randint(2, 20)
        tokens = {}
        for j in range(k):
            p = rnd.choice(paths)
            if op == "big_int" or rnd.random() < 0.5:
                tok = f"{BIG_INT_TOKEN}{j}"
                tokens[tok] = rnd.choice(HOSTILE_NUMBERS + ["1" + "0" * 5000, "1e400", "-0"])
                val: object = tok
            else:
                val = rnd.choice(HOSTILE_VALUES)
            try:
                obj = _set(obj, p, val)
            except (KeyError, IndexError, TypeError):
                pass
        text = json.dumps(obj)
        for tok, num in tokens.items():
            text = text.replace(f'"{tok}"', num)
        return text.encode()
    if op == "delete_key":
        dict_paths = [p for p in paths if p and isinstance(p[-1], str)]
        if dict_paths:
            p = rnd.choice(dict_paths)
            parent = obj
            for q in p[:-1]:
                parent = parent[q]  # type: ignore[index]
            parent.pop(p[-1], None)  # type: ignore[union-attr]
        return json.dumps(obj).encode()
    if op == "deep_nesting":
        depth = rnd.choice([100, 1000, 100000, 200000])
        nest = ("[" * depth + "]" * depth) if rnd.random() < 0.5 else ('{"a":' * depth + "1" + "}" * depth)
        p = rnd.choice(paths)
        tok = BIG_INT_TOKEN + "N"
        obj = _set(obj, p, tok)
        return json.dumps(obj).replace(f'"{tok}"', nest).encode()
    if op == "huge_list":
        p = rnd.choice(paths)
        obj = _set(obj, p, [rnd.choice([0, 1.5, "x", None])] * rnd.choice([10**4, 10**6]))
        return json.dumps(obj).encode()
    return mutate_text(data, op, rnd)


def mutate_member(name: str, data: bytes, rnd: random.Random) -> bytes:
    if name.endswith((".json", ".geojson")):
        return mutate_json(data, rnd.choice(JSON_OPS), rnd)
    return mutate_text(data, rnd.choice(TEXT_OPS), rnd)


def mutate_zip(path: Path, out: Path, rnd: random.Random) -> str:
    raw = path.read_bytes()
    how = rnd.choice(
        [
            "member",
            "member",
            "member",
            "metadata",
            "metadata",
            "flip_zip",
            "truncate_zip",
            "drop_member",
            "dup_member",
            "stored",
            "huge_metadata",
        ]
    )
    if how == "flip_zip":
        out.write_bytes(mutate_text(raw, "flip_bytes", rnd))
        return how
    if how == "truncate_zip":
        out.write_bytes(raw[: rnd.randrange(len(raw))])
        return how
    with zipfile.ZipFile(io.BytesIO(raw)) as z:
        members = [(i.filename, z.read(i.filename)) for i in z.infolist()]
    names = [m for m, _ in members]
    target = rnd.choice(names)
    if how in ("metadata", "huge_metadata"):
        meta = [n for n in names if n.endswith("metadata.json") or n.endswith("Metadata.csv")]
        target = meta[0] if meta else target
    buf = io.BytesIO()
    comp = zipfile.ZIP_STORED if how == "stored" else zipfile.ZIP_DEFLATED
    with warnings.catch_warnings(), zipfile.ZipFile(buf, "w", comp) as z:
        warnings.simplefilter("ignore")  # a duplicate member name is one of the mutations
        for name, data in members:
            if name == target and how == "drop_member":
                continue
            if name == target and how == "huge_metadata":
                data = data + b" " * (50 * 1024**2)  # 50 MB of padding (deflates to ~50 kB)
            elif name == target and how in ("member", "metadata", "stored"):
                data = mutate_member(name, data, rnd)
            z.writestr(name, data)
            if name == target and how == "dup_member":
                z.writestr(name + ".dup" if rnd.random() < 0.5 else name, mutate_member(name, data, rnd))
    out.write_bytes(buf.getvalue())
    return f"{how}:{target}"


def make_variant(src: Source, rnd: random.Random, out_dir: Path) -> tuple[Path, str]:
    """Write one hostile variant of ``src`` in ``out_dir``; return its path and what was done."""
    out = out_dir / ("input" + src.suffix)
    if src.form == "text":
        op = rnd.choice(TEXT_OPS)
        out.write_bytes(mutate_text(src.path.read_bytes(), op, rnd))
        return out, op
    if src.form == "json":
        op = rnd.choice(JSON_OPS)
        out.write_bytes(mutate_json(src.path.read_bytes(), op, rnd))
        return out, op
    if src.form == "zip":
        return out, mutate_zip(src.path, out, rnd)
    shutil.copytree(src.path, out)
    files = sorted(p for p in out.iterdir() if p.is_file())
    how = rnd.choice(["member", "member", "member", "delete", "empty_dir_member"])
    target = rnd.choice(files)
    if how == "delete":
        target.unlink()
    elif how == "empty_dir_member":
        target.unlink()
        target.mkdir()
    else:
        target.write_bytes(mutate_member(target.name, target.read_bytes(), rnd))
    return out, f"{how}:{target.name}"


def command(src: Source, path: Path) -> list[str]:
    if src.command == "info":
        return ["info", str(path)]
    if src.command == "track":
        return ["track", str(path), "--no-map"] if src.kind not in ("pdr_zip",) else ["track", str(path)]
    if src.command == "evaluate":
        return ["evaluate", str(path), "--budget"] + ([] if src.kind == "pdr_zip" else ["--no-map"])
    if src.command == "map":
        if zlib.crc32(str(path).encode()) % 2:
            # the same hostile plan under the map-matching particle filter
            return ["track", str(ROOT / "traces" / "hall_hand.pdr.zip"), "--map", str(path), "--match",
                    "--particles", "200"]
        return ["map", str(path)]
    if src.command == "calibration":
        return ["track", str(ROOT / "traces" / "office_hand_raw.pdr.zip"), "--calibration", str(path)]
    return ["track", str(ROOT / "traces" / "hall_hand.pdr.zip"), "--profile", str(path)]


# --------------------------------------------------------------------------- running
@dataclass
class Result:
    index: int
    kind: str
    command: str
    mutation: str
    rc: int | None  # None: timeout
    limit: str  # '' | 'timeout' | 'memory'
    stderr_tail: str
    seconds: float

    @property
    def finding(self) -> bool:
        return self.rc not in (0, 2) or bool(self.limit)


def _limit() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEM_LIMIT, MEM_LIMIT))


def pick(sources: list[Source], seed: int, index: int) -> tuple[Source, random.Random]:
    rnd = random.Random(f"pdr-fuzz-cli/{seed}/{index}")
    return rnd.choice(sources), rnd


def run_one(
    sources: list[Source], seed: int, index: int, tmp: Path, timeout: float = TIMEOUT_S, save: bool = True
) -> Result:
    src, rnd = pick(sources, seed, index)
    case = tmp / f"case{index}"
    case.mkdir(parents=True)
    try:
        path, mutation = make_variant(src, rnd, case)
        args = command(src, path)
        t = time.monotonic()
        try:
            p = subprocess.run(
                [sys.executable, "-m", "pdr", *args],
                cwd=case,
                capture_output=True,
                timeout=timeout,
                preexec_fn=_limit,
            )
            rc: int | None = p.returncode
            err = p.stderr.decode("utf-8", "replace")
            # pdr does not catch MemoryError: under the limit it ends in a traceback (exit 1) or a signal
            limit = "memory" if ("MemoryError" in err or "std::bad_alloc" in err or rc in (-9, 137)) else ""
        except subprocess.TimeoutExpired as e:
            rc, limit = None, "timeout"
            err = (e.stderr or b"").decode("utf-8", "replace") if isinstance(e.stderr, bytes) else ""
        dt = time.monotonic() - t
        tail = err.strip().splitlines()[-1] if err.strip() else ""
        res = Result(index, src.kind, src.command, mutation, rc, limit, tail[:500], dt)
        if res.finding and save:
            dest = FINDINGS / f"seed{seed}_case{index}_{src.kind}_{src.command}"
            if dest.exists():
                shutil.rmtree(dest)
            dest.mkdir(parents=True)
            if path.is_dir():
                shutil.copytree(path, dest / path.name)
            elif path.exists():
                shutil.copy(path, dest / path.name)
            (dest / "stderr.txt").write_text(err)
            (dest / "command.txt").write_text(
                "python -m pdr " + " ".join(args) + f"\nexit {rc} limit {limit or '-'}\nmutation {mutation}\n"
            )
        return res
    finally:
        shutil.rmtree(case, ignore_errors=True)


def run_many(
    sources: list[Source], seed: int, indices: list[int], tmp: Path, jobs: int = 2, save: bool = True
) -> list[Result]:
    with ThreadPoolExecutor(max_workers=jobs) as ex:
        return list(ex.map(lambda i: run_one(sources, seed, i, tmp, save=save), indices))


def summary(results: list[Result]) -> str:
    rows: dict[str, collections.Counter[str]] = collections.defaultdict(collections.Counter)
    for r in results:
        key = f"{r.kind} ({r.command})"
        rows[key]["n"] += 1
        rows[key]["0" if r.rc == 0 else "2" if r.rc == 2 else "other"] += 1
        rows[key]["timeouts"] += r.limit == "timeout"
        rows[key]["memory"] += r.limit == "memory"
    lines = [
        f"{'input kind (command)':38} {'n':>5} {'exit 0':>7} {'exit 2':>7} {'other':>6} {'timeout':>8} {'memory':>7}"
    ]
    tot: collections.Counter[str] = collections.Counter()
    for key in sorted(rows):
        c = rows[key]
        tot.update(c)
        lines.append(
            f"{key:38} {c['n']:5} {c['0']:7} {c['2']:7} {c['other']:6} {c['timeouts']:8} {c['memory']:7}"
        )
    lines.append(
        f"{'total':38} {tot['n']:5} {tot['0']:7} {tot['2']:7} {tot['other']:6} {tot['timeouts']:8} {tot['memory']:7}"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args(argv)
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="pdr_fuzz_cli_") as d:
        tmp = Path(d)
        sources = build_sources(tmp / "sources")
        results = run_many(sources, a.seed, list(range(a.examples)), tmp / "cases", a.jobs)
    print(summary(results))
    bad = [r for r in results if r.finding]
    for r in bad:
        print(
            f"FINDING case {r.index}: {r.kind} {r.command} [{r.mutation}] exit {r.rc} {r.limit}: {r.stderr_tail}"
        )
    print(
        f"{len(results)} examples, seed {a.seed}, {len(bad)} findings, {time.monotonic() - t0:.0f} s"
        + (f" (saved under {FINDINGS})" if bad else "")
    )
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
