"""The Meshcat replay file renders in a real browser and follows the vehicle (needs Debian's
chromium, which ``.ci/run`` installs; skipped where it is missing)."""

import shutil
import subprocess

import numpy as np
import pytest

from aerialftc.cli import main

CHROMIUM = shutil.which("chromium")
WIDTH, HEIGHT = 800, 600  # small: headless chromium renders every frame in software
# virtual time from opening the page (the replay starts once loaded, well under 1 s here):
# early in the climb, later in it, and near the 3 s flight's end
BUDGETS_MS = (1200, 2000, 3000)


def _magenta(img):
    """Pixels of the vehicle marker (magenta, shaded by the lights): red and blue alike and well
    above green. No other object of the scene is magenta."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r > 2.0 * g + 40.0) & (b > 2.0 * g + 40.0) & (np.abs(r - b) < 60.0)


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed")
def test_replay_html_renders_and_keeps_the_vehicle_in_view(tmp_path):
    from PIL import Image

    out = tmp_path / "run"
    argv = ["fly", "sample-mission", "--duration", "3", "--meshcat", "--out", str(out), "--quiet"]
    assert main(argv) == 0
    html = out / "replay.html"
    assert html.stat().st_size > 100_000
    shots = []
    for budget in BUDGETS_MS:
        shot = tmp_path / f"shot_{budget}.png"
        subprocess.run(
            [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             "--no-first-run", f"--user-data-dir={tmp_path / 'profile'}",
             f"--window-size={WIDTH},{HEIGHT}", f"--virtual-time-budget={budget}",
             f"--screenshot={shot}", html.as_uri()],
            check=True, capture_output=True, timeout=300,
        )  # fmt: skip
        img = np.asarray(Image.open(shot).convert("RGB"), dtype=float)
        assert img.shape[:2] == (HEIGHT, WIDTH)
        shots.append(img)
    for budget, img in zip(BUDGETS_MS, shots, strict=True):
        # not blank: the grid, the sky gradient, the vehicle and the paths give many colours
        assert img.std() > 10.0
        assert len(np.unique(img.reshape(-1, 3), axis=0)) > 200
        # the vehicle's dark rotor discs are drawn (no dark pixels in an empty scene)
        assert (img.max(axis=2) < 60).sum() > 50
        # the marker is drawn, and its stem's foot (the vehicle) sits at the image centre: the
        # chase view keeps the vehicle in the middle while it climbs ~1.4 m in a view ~2.4 m tall
        ys, xs = np.nonzero(_magenta(img))
        assert len(ys) > 100, f"no vehicle marker in the frame at {budget} ms"
        foot_y = ys.max()
        foot_x = xs[ys == foot_y].mean()
        assert abs(foot_x - WIDTH / 2) < 0.06 * WIDTH, (budget, foot_x, foot_y)
        assert abs(foot_y - HEIGHT / 2) < 0.06 * HEIGHT, (budget, foot_x, foot_y)
    # ... and the replay did play: the scene around the centred vehicle moved between the shots
    moved = np.abs(shots[0] - shots[-1]).max(axis=2) > 30
    assert moved.mean() > 0.005
