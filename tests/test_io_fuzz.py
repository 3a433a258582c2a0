"""Property tests: corrupted real and fixture recordings raise only TraceError, or read with warnings."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
from _io_fuzz import OPS, make_case, sources
from conftest import SHARED_DATA
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pdr.errors import TraceError
from pdr.io import read_trace
from pdr.io.native import write_trace

SRC = sources(SHARED_DATA if SHARED_DATA.is_dir() else None)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(sorted(SRC)), op=st.sampled_from(OPS), seed=st.integers(0, 2**32 - 1))
def test_corrupted_inputs_raise_only_trace_error(name, op, seed):
    with tempfile.TemporaryDirectory() as d:
        p = make_case(SRC[name], op, seed, Path(d))
        try:
            tr = read_trace(p)
        except TraceError as e:
            assert str(e)  # a message naming the file
            return
        assert tr.sensors
        for s in tr.sensors.values():
            assert len(s) > 0


@pytest.fixture(scope="module")
def native_bytes(tmp_path_factory) -> bytes:
    tr = read_trace(Path(__file__).parent / "fixtures" / "io" / "ipin_counter.txt")
    return write_trace(tr, tmp_path_factory.mktemp("n") / "x.pdr.zip", cache=False).read_bytes()


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(pos=st.integers(0, 10**6), junk=st.binary(min_size=0, max_size=16), cut=st.booleans())
def test_corrupted_native_zip(native_bytes, pos, junk, cut):
    pos %= len(native_bytes)
    data = native_bytes[:pos] if cut else native_bytes[:pos] + junk + native_bytes[pos + len(junk):]
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "x.pdr.zip"
        p.write_bytes(data)
        try:
            read_trace(p)
        except TraceError:
            pass
