"""The replay page as a newcomer sees it (issue 19): the toolbar on one row at 1280 px, a cone only with an accuracy."""

from __future__ import annotations

import re
import time

import pytest

from pdr.cli import main
from pdr.resources import traces_dir


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    out = tmp_path_factory.mktemp("layout") / "page.html"
    walks = [str(traces_dir() / "hall_hand.pdr.zip"), str(traces_dir() / "office_hand_raw.pdr.zip")]
    assert main(["replay", *walks, "--match", "--compare", "heading=compass", "--out", str(out)]) == 0
    return out


def _rows(b) -> int:
    return len(b.js("return [...new Set([...document.getElementById('bar').children].map(function (k) {"
                    " return Math.round(k.getBoundingClientRect().top + k.getBoundingClientRect().height / 2); }))]"))


def test_the_toolbar_is_one_row_at_1280_px_playing_or_not(browser, page):
    browser.open(page)
    one = browser.js("return document.getElementById('bar').offsetHeight")
    assert _rows(browser) == 1
    browser.js("window.pdrReplay.setSpeed(60); window.pdrReplay.play()")
    time.sleep(1.5)
    assert browser.js("return window.pdrReplay.playing()")
    assert browser.js("return document.getElementById('bar').offsetHeight") == one and _rows(browser) == 1
    browser.js("window.pdrReplay.pause()")
    assert browser.js("return document.getElementById('bar').offsetHeight") == one


def test_no_cone_before_the_heading_has_an_accuracy(browser, page):
    browser.open(page)
    browser.js("window.pdrReplay.setTime(window.pdrReplay.timeRange()[0] + 30)")
    shown = browser.js("return [...document.querySelectorAll('.cone')].map(function (c) { return c.getAttribute('display'); })")
    sig = [p.get("sigma_deg") for p in browser.js("return window.pdrReplay.walkerPositions()") if p["kind"] != "truth"]
    assert [d == "inline" for d in shown] == [s is not None and s < 90 for s in sig]
    assert "inline" in shown  # the fused walkers have an accuracy by then

def test_a_first_guess_draws_no_disc(browser, page, tmp_path):
    """σ of 90° or more (the filter's guess before the compass's first fix) is no accuracy: no cone."""
    text = page.read_text(encoding="utf-8")
    guessed = re.sub(r'"ss":\[[^\]]*\]', lambda m: re.sub(r"-?\d+(\.\d+)?", "120", m.group(0)), text)
    assert guessed != text
    other = tmp_path / "guess.html"
    other.write_text(guessed, encoding="utf-8")
    browser.open(other)
    browser.js("window.pdrReplay.setTime(window.pdrReplay.timeRange()[0] + 30)")
    assert [p.get("sigma_deg") for p in browser.js("return window.pdrReplay.walkerPositions()")
            if p["kind"] in ("dead-reckoning", "map-match")] == [120, 120]
    assert "inline" not in browser.js(
        "return [...document.querySelectorAll('.cone')].map(function (c) { return c.getAttribute('display'); })")
