"""A trace names only a shipped plan; any other plan comes from --map (a recording is untrusted)."""

from __future__ import annotations

import dataclasses

import pytest

from pdr.io import read_trace
from pdr.pipeline.run import resolve_map
from pdr.resources import maps_dir, traces_dir


@pytest.fixture(scope="module")
def walk():
    return read_trace(traces_dir() / "hall_hand.pdr.zip")


def _naming(tr, name, **extra):
    return dataclasses.replace(tr, metadata=dataclasses.replace(
        tr.metadata, extra={**tr.metadata.extra, "map_file": name, **extra}))


def test_a_shipped_plan_is_found_by_its_name(walk):
    path, _ = resolve_map(walk)
    assert path == str((maps_dir() / "hall.geojson").resolve())
    path, level = resolve_map(_naming(walk, "museum.imdf", level_id="G"))
    assert path.endswith("museum.imdf") and level == "G"


@pytest.mark.parametrize("name", ["/dev/zero", "/dev/stdin", "/", "..", "../maps/hall.geojson", ".",
                                  str(maps_dir() / "hall.geojson"), "../../etc/passwd", "hall.geojson\0x"])
def test_anything_else_a_trace_names_is_not_read(walk, name):
    assert resolve_map(_naming(walk, name)) == (None, None)


def test_a_simulated_walk_on_another_plan_records_its_path_for_the_user(tmp_path):
    import shutil

    from pdr.floorplan import load_floorplan
    from pdr.simulate import SimConfig, simulate_walk

    plan = tmp_path / "plan.geojson"
    shutil.copy(maps_dir() / "office.geojson", plan)
    tr = simulate_walk(load_floorplan(plan), SimConfig(seed=1, duration_s=30), map_file=str(plan))
    assert tr.metadata.extra["map_file"] == str(plan.resolve())
    assert resolve_map(tr) == (None, None)
