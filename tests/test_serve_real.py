"""pdr serve on real walks (Microsoft site 1, 50 Hz, phone in the hand) against pdr track on the recording."""

from __future__ import annotations

import argparse

import pytest
from _push import compare_with_track, entries_from_trace, messages, serve_in_process

from pdr.commands.serve import add_arguments, build_config
from pdr.io import read_trace
from pdr.serve.session import SessionLimits


@pytest.mark.parametrize("k,revised,profiled", [(0, False, False), (10, True, False), (0, False, True)])
def test_real_walks_served_equal_pdr_track_causal(shared_data, tmp_path, k, revised, profiled):
    """Walk 10's first step is dropped while its run's median is that of its first seconds, kept once
    the run goes on (the batch's answer): the track is revised from there, and ends equal. With a
    walker's profile (a holding offset, the phone's gyro yaw bias) both take it alike."""
    walks = sorted((shared_data / "ms-site1-f1" / "site1" / "F1" / "path_data_files").glob("*.txt"))
    tr = read_trace(walks[k])
    p = argparse.ArgumentParser()
    add_arguments(p)
    extra = []
    if profiled:  # pdr serve --profile, pdr track --profile
        from pdr.motion.stride import StrideProfile

        StrideProfile(heading_offset_deg=3.0, gyro_bias_deg_s=0.15).save(tmp_path / "me.json")
        extra = ["--profile", str(tmp_path / "me.json")]
    cfg = build_config(p.parse_args(extra))
    cfg.limits = SessionLimits(max_samples_per_s=1e9)
    s, rec = serve_in_process(messages(entries_from_trace(tr, epoch_s=0.0), 0.5), cfg, tmp_path)
    if profiled:
        assert s.recipe.config.fusion.gyro_bias_deg_s == 0.15
    c = compare_with_track(s, rec, tmp_path / "t.json", *extra)
    assert c["served"] == c["batch"] == c["matched"] > 20
    assert c["max_dt_s"] < 1e-6 and c["max_dxy_m"] < 0.01
    assert (s.live.revision > 0) == revised
