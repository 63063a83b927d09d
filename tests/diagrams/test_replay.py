"""The Meshcat replay file renders in a real browser (slow; needs Debian's chromium)."""

import shutil
import subprocess

import numpy as np
import pytest

from aerialftc.cli import main

CHROMIUM = shutil.which("chromium")


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed")
def test_replay_html_renders_the_scene(tmp_path):
    from PIL import Image

    out = tmp_path / "run"
    assert (
        main(
            ["fly", "sample-mission", "--duration", "3", "--meshcat", "--out", str(out), "--quiet"]
        )
        == 0
    )
    html = out / "replay.html"
    assert html.stat().st_size > 100_000
    shot = tmp_path / "shot.png"
    subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--no-first-run", f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1024,768",
         "--virtual-time-budget=15000", f"--screenshot={shot}", html.as_uri()],
        check=True, capture_output=True, timeout=180,
    )  # fmt: skip
    img = np.asarray(Image.open(shot).convert("RGB"), dtype=float)
    assert img.shape[:2] == (768, 1024)
    # not blank: the grid, the sky gradient, the vehicle and the path give many distinct colours
    assert img.std() > 10.0
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 200
    # the vehicle's dark rotor discs are drawn somewhere (no dark pixels in an empty scene)
    assert (img.max(axis=2) < 60).sum() > 50
