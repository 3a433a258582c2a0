"""Consistency checks that warn instead of drawing a confidently wrong track (issue 9, item 9)."""

from __future__ import annotations

from _track_helpers import synth_walk

from pdr.io import read_trace
from pdr.pipeline.run import PipelineConfig, run_pipeline
from pdr.resources import traces_dir


def _reversed_warnings(res):
    return [w for w in res.info.get("warnings", []) if "walking axis and the motion disagree" in w]


def test_a_phone_pointing_backwards_is_warned_about():
    # held in the hand but turned round (+y toward the walker's back): the track runs backwards
    res = run_pipeline(synth_walk(mount_deg=(180.0, 0.0, 0.0), seed=1), PipelineConfig(carry="hand"))
    (w,) = _reversed_warnings(res)
    assert "check --carry" in w


def test_no_warning_on_walks_that_go_forwards(shared_data):
    assert not _reversed_warnings(run_pipeline(synth_walk(seed=1), PipelineConfig(carry="hand")))
    for name in ("hall_hand", "office_hand_raw"):
        assert not _reversed_warnings(run_pipeline(read_trace(traces_dir() / f"{name}.pdr.zip")))
    for path in sorted((shared_data / "ms-site1-f1" / "site1" / "F1" / "path_data_files").glob("*.txt"))[:8]:
        assert not _reversed_warnings(run_pipeline(read_trace(path))), path.name
