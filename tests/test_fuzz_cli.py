"""A fast derandomised subset of bench/fuzz_cli.py (issue 13, Targets).

Fixed seed; the first example of every input kind and command (21 pairs), then more up to
``N_CASES`` (21: the suite's time), each a hostile variant run through ``python -m pdr`` under a 2 GB
address-space limit and 60 s: every exit is 0 or 2 and no limit is hit.
The long run: ``python bench/fuzz_cli.py --examples 1000``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))

import fuzz_cli  # noqa: E402

SEED = 0
N_CASES = 21
# index -> description of a current finding (xfail, strict=False); none today.
KNOWN: dict[int, str] = {}


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> dict[int, fuzz_cli.Result]:
    tmp = tmp_path_factory.mktemp("fuzz_cli")
    sources = fuzz_cli.build_sources(tmp / "sources")
    seen: set[tuple[str, str]] = set()
    first: list[int] = []
    i = 0
    while len(seen) < len({(s.kind, s.command) for s in sources}) and i < 5000:
        src, _ = fuzz_cli.pick(sources, SEED, i)
        if (src.kind, src.command) not in seen:
            seen.add((src.kind, src.command))
            first.append(i)
        i += 1
    rest = [j for j in range(10_000) if j not in first][: max(0, N_CASES - len(first))]
    chosen = sorted(first + rest)
    out = fuzz_cli.run_many(sources, SEED, chosen, tmp / "cases", jobs=2, save=False)
    return {r.index: r for r in out}


def test_every_input_kind_is_covered(results: dict[int, fuzz_cli.Result]) -> None:
    kinds = {r.kind for r in results.values()}
    assert {
        "microsoft",
        "ipin",
        "sensorlogger_dir",
        "sensorlogger_zip",
        "pdr_zip",
        "plan_geojson",
        "imdf_dir",
        "calibration",
        "profile",
    } <= kinds
    assert {r.command for r in results.values()} == {"info", "track", "evaluate", "map", "calibration", "profile"}
    assert len(results) >= N_CASES


@pytest.mark.parametrize("slot", range(N_CASES))
def test_hostile_variant_exits_0_or_2_within_limits(results: dict[int, fuzz_cli.Result], slot: int) -> None:
    ordered = sorted(results)
    r = results[ordered[slot]]
    if r.index in KNOWN and r.finding:
        pytest.xfail(KNOWN[r.index])
    assert not r.finding, (
        f"case {r.index}: {r.kind} via {r.command} [{r.mutation}] exit {r.rc} limit {r.limit or '-'}: "
        f"{r.stderr_tail}"
    )
