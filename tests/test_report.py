"""The run report: a self-contained page, rendered by a real browser (headless Chromium)."""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest

from kinetrack.pipeline import Pipeline, resolve_config
from kinetrack.report import draw_overlay, run_sinks, thumbnail, write_report
from kinetrack.synth import SceneConfig, render
from kinetrack.video import read_image

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
BROWSER_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--virtual-time-budget=5000"]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    scene = render(SceneConfig(size=(320, 240), n_frames=24, n_objects=2, start_frames=(6, 23), rng=3))
    out = tmp_path_factory.mktemp("report")
    config = resolve_config(overrides={"output.overlay": False})
    Pipeline(config).run(scene, out, progress=False, truth=scene.truth, sinks=run_sinks(config))
    return out / "report.html"


def test_the_report_inlines_every_picture(report):
    html = report.read_text()
    assert "src='data:image/png;base64," in html and "src='" + "file:" not in html
    assert not re.search(r"src='(?!data:)", html)  # nothing refers to a file beside the page
    for text in ("Scores against ground truth", "Declarations", "Detection statistic", "Map", "Configuration"):
        assert text in html


@pytest.mark.skipif(CHROMIUM is None, reason="needs Chromium (Debian package chromium; `make test` installs it when it can)")
def test_chromium_renders_the_report_with_all_its_pictures(report, tmp_path):
    dom = subprocess.run([CHROMIUM, *BROWSER_FLAGS, "--dump-dom", report.as_uri()], capture_output=True, text=True, timeout=120, check=True).stdout
    loaded = re.search(r'data-images-loaded="(\d+)"', dom)
    total = re.search(r'data-images-total="(\d+)"', dom)
    assert loaded and total, dom[:500]
    assert int(total.group(1)) >= 3 and loaded.group(1) == total.group(1)  # thumbnail, statistic, map
    shot = tmp_path / "report.png"
    subprocess.run([CHROMIUM, *BROWSER_FLAGS, "--window-size=1100,1600", f"--screenshot={shot}", report.as_uri()], capture_output=True, timeout=120, check=True)
    image = read_image(shot)
    assert image.shape[:2] == (1600, 1100)
    assert image.std() > 20 and (image < 128).mean() > 0.01  # text and plots, not a blank page


def test_write_report_names_a_missing_plot(tmp_path):
    path = write_report(tmp_path / "r.html", title="t <&>", summary={"frames": 3}, plots=[("Map", tmp_path / "none.png", "c")])
    html = path.read_text()
    assert "t &lt;&amp;&gt;" in html and "none.png was not written" in html


def test_overlay_and_thumbnail_draw_without_changing_the_input():
    image = np.full((120, 160, 3), 90, np.uint8)
    mask = np.zeros((120, 160), bool)
    mask[40:60, 50:80] = True
    out = draw_overlay(image, boxes=np.array([[50.0, 40, 30, 20]]), ids=[3], masks=[mask], statistics=[1.0, 50.0, 3000.0], threshold=2500.0, label="frame 2")
    assert (image == 90).all() and out.shape == image.shape
    assert (out[mask] != 90).any(axis=1).mean() > 0.9 and (out[-48:] != 90).any()  # tinted mask, statistic strip
    thumb = thumbnail(image, np.array([50.0, 40, 30, 20]), mask, size=64)
    assert thumb.shape == (64, 64, 3) and (thumb != 90).any()
