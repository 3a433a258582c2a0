"""Every command's JSON is strict JSON: a NaN or an infinity in a result is written as null (issue 13, item 8).

Python's ``json`` writes ``NaN`` / ``Infinity``, which no strict parser reads, or raises
"Out of range float values" with ``allow_nan=False`` (exit 1). The commands write through
:func:`pdr.commands._common.dumps_json`; here a NaN is forced into a result and the output
is read back with a parser that refuses the constants.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _track_helpers import run_cli  # noqa: E402

from pdr.commands._common import dumps_json, strict_json  # noqa: E402


def _strict_loads(text: str):
    """``json.loads`` that refuses ``NaN``, ``Infinity`` and ``-Infinity``."""

    def refuse(name: str):
        raise ValueError(f"not JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_dumps_json_writes_null_for_non_finite_and_keeps_the_rest():
    obj = {"a": [1.0, math.nan, (math.inf, -math.inf)], "b": {"c": 2, "d": "NaN"}, "e": None, "f": True}
    d = _strict_loads(dumps_json(obj, indent=1))
    assert d == {"a": [1.0, None, [None, None]], "b": {"c": 2, "d": "NaN"}, "e": None, "f": True}
    # finite input: exactly json.dumps (one call, the same text)
    fin = {"x_m": 1.25, "steps": [{"t_s": 3.0}], "n": 4}
    assert dumps_json(fin) == json.dumps(fin)
    assert dumps_json(fin, indent=1) == json.dumps(fin, indent=1)
    assert strict_json([math.nan, 1.0]) == [None, 1.0]


def test_track_json_with_a_nan_in_the_result(walk_file, capsys, monkeypatch):
    import pdr.pipeline.run

    real = pdr.pipeline.run.run_pipeline

    def with_nan(*a, **k):
        res = real(*a, **k)
        res.x_m[0] = math.nan
        res.heading_deg[1] = math.inf
        return res

    monkeypatch.setattr(pdr.pipeline.run, "run_pipeline", with_nan)
    code, out, err = run_cli(["track", walk_file, "--output-format", "json"], capsys)
    assert code == 0, err
    d = _strict_loads(out)
    assert d["steps"][0]["x_m"] is None and d["steps"][1]["heading_deg"] is None
    assert isinstance(d["steps"][0]["y_m"], float) and isinstance(d["steps"][2]["x_m"], float)


def test_evaluate_json_with_a_nan_in_the_result(walk_file, capsys, monkeypatch):
    import importlib

    mod = importlib.import_module("pdr.pipeline.evaluate")  # the module (``pdr.pipeline.evaluate`` is also a function)
    real = mod.evaluate

    def with_nan(*a, **k):
        ev = real(*a, **k)
        ev.pooled["mean_m"] = math.nan
        ev.rows[0].stats["median_m"] = -math.inf
        return ev

    monkeypatch.setattr(mod, "evaluate", with_nan)
    code, out, err = run_cli(["evaluate", walk_file, "--json"], capsys)
    assert code == 0, err
    d = _strict_loads(out)
    assert d["pooled"]["mean_m"] is None and d["traces"][0]["median_m"] is None
    assert d["failures"] == [] and isinstance(d["pooled"]["n"], int)
