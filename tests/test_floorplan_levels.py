"""Levels of a multi-level venue: id, ordinal and name, the empty level skipped, ``level=`` resolved.

The fixture is the shape of a real IMDF export that pdr once refused: two levels of ordinal 0,
one of them with no units, and two levels both named "1" (the empty one and the first floor).
"""

from __future__ import annotations

import copy
import json
import shutil
import zipfile
from pathlib import Path

import pytest

from pdr.cli import main
from pdr.errors import FloorPlanError
from pdr.floorplan import load_floorplan
from pdr.floorplan.levels import Level, choose_level, level_keys
from tests._floorplan_helpers import MAPS, box, feat, write_plan

G_ID = "50b348b0-6ca6-56bf-ae7f-b1f6c0209fd4"  # Ground floor, short name G, ordinal 0
F1_ID = "5abec384-5ea1-5a69-8c58-d815b4453397"  # Floor 1, short name 1, ordinal 1
EMPTY_ID = "e0e0e0e0-0000-5000-8000-000000000000"  # no units


def _venue(tmp_path: Path, name: str = "venue.imdf", ground_named_1: bool = False) -> Path:
    """maps/museum.imdf with an empty level of ordinal 0 listed first and two levels named "1"."""
    d = tmp_path / name
    shutil.copytree(MAPS / "museum.imdf", d)
    doc = json.loads((d / "level.geojson").read_text())
    ground, first = doc["features"]
    assert (ground["id"], first["id"]) == (G_ID, F1_ID)
    empty = copy.deepcopy(ground)
    empty["id"] = EMPTY_ID
    empty["properties"].update(ordinal=0, name={"en": "1"}, short_name={"en": "1"})
    first["properties"]["name"] = {"en": "1"}
    if ground_named_1:
        ground["properties"].update(name={"en": "1"}, short_name={"en": "1"})
    doc["features"] = [empty, ground, first]
    (d / "level.geojson").write_text(json.dumps(doc))
    units = json.loads((d / "unit.geojson").read_text())["features"]
    assert not any(u["properties"]["level_id"] == EMPTY_ID for u in units)
    return d


def test_the_empty_level_is_skipped_with_a_warning(tmp_path) -> None:
    fp = load_floorplan(_venue(tmp_path))
    assert fp.level_id == G_ID and fp.level == "G" and fp.walkable_area_m2 > 500
    assert fp.levels == ("G", "1")  # the levels with something walkable, each by a name that loads it
    assert [(lv.id, lv.ordinal, lv.name, lv.short_name, lv.walkable) for lv in fp.level_info] == [
        (EMPTY_ID, 0.0, "1", "1", False), (G_ID, 0.0, "Ground floor", "G", True), (F1_ID, 1.0, "1", "1", True)]
    assert fp.warnings == (f"{fp.source}: level id {EMPTY_ID!r} (ordinal 0, name '1') skipped: nothing walkable on it",)
    assert fp.summary()["level_info"][0] == {"id": EMPTY_ID, "ordinal": 0.0, "name": "1", "short_name": "1",
                                             "walkable": False}
    # the same from a zip of the folder
    z = tmp_path / "venue.zip"
    with zipfile.ZipFile(z, "w", zipfile.ZIP_DEFLATED) as zf:
        for p in sorted((tmp_path / "venue.imdf").iterdir()):
            zf.write(p, f"venue/{p.name}")
    fz = load_floorplan(z)
    assert fz.level_id == G_ID and fz.levels == fp.levels and len(fz.warnings) == 1


@pytest.mark.parametrize(("want", "got"), [
    (G_ID, G_ID), (F1_ID, F1_ID),  # ids
    ("0", G_ID), ("1", F1_ID), ("1.0", F1_ID),  # ordinals (0 and "1" also name the empty level)
    ("G", G_ID), ("Ground floor", G_ID),  # names
])
def test_level_by_id_ordinal_or_name(tmp_path, want: str, got: str) -> None:
    fp = load_floorplan(_venue(tmp_path), level=want)
    assert fp.level_id == got and fp.level == {G_ID: "G", F1_ID: "1"}[got]
    assert len(fp.doors) == (6 if got == G_ID else 5)


def test_the_empty_level_asked_for(tmp_path) -> None:
    with pytest.raises(FloorPlanError, match=rf"venue\.imdf: level '{EMPTY_ID}': nothing walkable on the level it "
                                             rf"names \(id '{EMPTY_ID}' \(ordinal 0, name '1'\)\); levels with "
                                             rf"walkable area: id '{G_ID}' \(ordinal 0, name 'Ground floor', "
                                             rf"short name 'G'\); id '{F1_ID}' \(ordinal 1, name '1'\)"):
        load_floorplan(_venue(tmp_path), level=EMPTY_ID)
    with pytest.raises(FloorPlanError, match=r"no level 'Mezzanine': expected the id, name, short name or ordinal "
                                             rf"of one of the levels: id '{EMPTY_ID}' \(ordinal 0, name '1'\); "):
        load_floorplan(tmp_path / "venue.imdf", level="Mezzanine")


def test_an_ambiguous_level_lists_the_candidates(tmp_path) -> None:
    d = _venue(tmp_path, ground_named_1=True)
    msg = (rf"venue\.imdf: level '1' is ambiguous: it names 2 levels with walkable area: id '{G_ID}' \(ordinal 0, "
           rf"name '1'\); id '{F1_ID}' \(ordinal 1, name '1'\); choose one by its id \(e\.g\. --level {G_ID}\)")
    with pytest.raises(FloorPlanError, match=msg):
        load_floorplan(d, level="1")
    fp = load_floorplan(d)
    # every name in levels loads its level: "0" names the ground floor and the empty level; F1 needs its id
    assert fp.levels == ("0", F1_ID)
    assert [load_floorplan(d, level=k).level_id for k in fp.levels] == [G_ID, F1_ID]
    assert load_floorplan(d, level=F1_ID).level == F1_ID


def test_pdr_map_lists_the_levels_of_the_venue(tmp_path, capsys) -> None:
    d = _venue(tmp_path)
    assert main(["map", str(d)]) == 0
    out = capsys.readouterr().out
    assert "levels: G, 1" in out and "level G: walkable" in out and "level 1: walkable" in out
    assert main(["map", str(d), "--level", "1", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert [lv["level"] for lv in rep["levels"]] == ["1"] and rep["levels"][0]["doors"] == 5


def test_pdr_map_warns_of_the_skipped_level(tmp_path, capsys) -> None:
    assert main(["map", str(_venue(tmp_path))]) == 0
    out = capsys.readouterr()
    assert f"warning: {tmp_path / 'venue.imdf'}: level id '{EMPTY_ID}'" in out.err
    assert f"{EMPTY_ID} (ordinal 0, name '1', nothing walkable: skipped)" in out.out


def test_pdr_schema_levels(tmp_path) -> None:
    levels = [{"id": "B1", "ordinal": -1, "name": "Basement"}, {"id": "L1", "ordinal": 0},
              {"id": "X", "ordinal": 0, "name": "Plant"}]
    p = write_plan(tmp_path / "three.geojson", [
        feat("room", "Polygon", box(0, 0, 5, 4), level="B1"),
        feat("room", "Polygon", box(0, 0, 8, 4), level="L1"),
        feat("wall", "LineString", [[0, 0], [1, 1]], level="X"),  # a wall is not walkable
    ], levels=levels)
    fp = load_floorplan(p)
    assert fp.level == "L1" and fp.levels == ("Basement", "L1") and fp.walkable_area_m2 == pytest.approx(32.0)
    assert fp.warnings == (f"{p}: level id 'X' (ordinal 0, name 'Plant') skipped: nothing walkable on it",)
    assert load_floorplan(p, level="Basement").walkable_area_m2 == pytest.approx(20.0)
    assert load_floorplan(p, level="0").level == "L1"  # ordinal 0: L1 and the empty X
    # a room without a "level" lies on every level
    q = write_plan(tmp_path / "all.geojson", [feat("space", "Polygon", box(0, 0, 2, 2))], levels=levels)
    assert all(lv.walkable for lv in load_floorplan(q).level_info)
    assert [w.split(": ", 1)[1][:33] for w in load_floorplan(q).warnings] == ["2 walkable levels share ordinal 0"]
    # nothing walkable anywhere: refused, every level listed
    r = write_plan(tmp_path / "none.geojson", [feat("wall", "LineString", [[0, 0], [1, 1]], level="X")], levels=levels)
    with pytest.raises(FloorPlanError, match=r"none\.geojson: empty plan: expected something walkable on some level, "
                                             r"found nothing on the 3 levels \(id 'B1' \(ordinal -1, name 'Basement'\)"):
        load_floorplan(r)


def test_two_walkable_levels_of_ordinal_0_warn_by_default(tmp_path) -> None:
    p = write_plan(tmp_path / "twins.geojson", [
        feat("room", "Polygon", box(0, 0, 5, 4), level="A"),
        feat("room", "Polygon", box(0, 0, 8, 4), level="B"),
    ], levels=[{"id": "A", "ordinal": 0}, {"id": "B", "ordinal": 0}])
    fp = load_floorplan(p)
    assert fp.level == "A" and fp.levels == ("A", "B")
    assert fp.warnings == (f"{p}: 2 walkable levels share ordinal 0 (id 'A' (ordinal 0); id 'B' (ordinal 0)); "
                           "loaded 'A'; choose another with --level ID",)
    with pytest.raises(FloorPlanError, match=r"level '0' is ambiguous: it names 2 levels"):
        load_floorplan(p, level="0")


def test_choose_level_rules() -> None:
    lv = [Level("x", None, "Roof"), Level("a", -1.0, "B"), Level("b", 0.0, "", "", walkable=False)]
    assert choose_level(lv, None, "p")[0].id == "x"  # no walkable level of ordinal 0: the first walkable
    assert choose_level([], None, "p") == (None, [])
    with pytest.raises(FloorPlanError, match=r"p: no level 'a2': the plan has no levels"):
        choose_level([], "a2", "p")
    assert choose_level(lv, "-1", "p")[0].id == "a"
    with pytest.raises(FloorPlanError, match="no level 'nan'"):
        choose_level(lv, "nan", "p")
    assert level_keys(lv) == {"x": "Roof", "a": "B"}
    assert Level("b", 0.0).describe() == "id 'b' (ordinal 0)" and Level("r", None, "Roof").label == "Roof"


def test_every_command_that_takes_a_map_takes_level(tmp_path, capsys) -> None:
    from pdr.resources import maps_dir, traces_dir

    walk = traces_dir() / "museum_swing.pdr.zip"  # made on museum.imdf level G
    imdf = maps_dir() / "museum.imdf"
    for cmd in (["track", str(walk), "--out", str(tmp_path / "t.json")], ["evaluate", str(walk)],
                ["demo", "--trace", str(walk), "--out", str(tmp_path / "d.png")]):
        assert main(cmd + ["--map", str(imdf), "--level", "G"]) == 0, cmd
        capsys.readouterr()
    assert main(["track", str(walk), "--map", str(imdf), "--level", "Mezzanine"]) == 2
    assert "no level 'Mezzanine'" in capsys.readouterr().err
    assert main(["track", str(walk), "--no-map", "--level", "G"]) == 2
    assert "--level G: expected a floor plan" in capsys.readouterr().err
