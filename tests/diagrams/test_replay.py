"""The Meshcat replay file renders in a real browser and follows the vehicle (needs Debian's
chromium, which ``.ci/run`` installs; skipped where it is missing)."""

import itertools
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
    above green (a lit face reaches (255, 108, 244)). No other object of the scene is magenta."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (r > 1.6 * g + 40.0) & (b > 1.6 * g + 40.0) & (np.abs(r - b) < 60.0)


def _cyan(img):
    """Pixels of the heading vane (cyan, shaded): green and blue alike and well above red."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return (g > 1.6 * r + 40.0) & (b > 1.6 * r + 40.0) & (np.abs(g - b) < 60.0)


def _screenshots(html, tmp_path, budgets):
    from PIL import Image

    shots = []
    for budget in budgets:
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
    return shots


def _marker_foot(img, budget):
    """The foot of the marker's stem (the vehicle) in pixels, (x, y): the end of the magenta
    run down from the ball's top (the world axes at the origin, drawn where the vehicle is not,
    blend red and blue into a few magenta pixels below it)."""
    mask = _magenta(img)
    ys, xs = np.nonzero(mask)
    assert len(ys) > 100, f"no vehicle marker in the frame at {budget} ms"
    top = ys.min()
    x0 = int(round(xs[ys == top].mean()))
    band = mask[:, max(0, x0 - 6) : x0 + 7]
    y = top
    while y + 1 < band.shape[0] and band[y + 1 : y + 4].any():  # gaps of up to 2 rows
        y += 1 + int(np.argmax(band[y + 1 : y + 4].any(axis=1)))
    return xs[ys == y].mean(), y


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed")
def test_replay_html_renders_and_keeps_the_vehicle_in_view(tmp_path):
    out = tmp_path / "run"
    argv = ["fly", "sample-mission", "--duration", "3", "--meshcat", "--out", str(out), "--quiet"]
    assert main(argv) == 0
    html = out / "replay.html"
    assert html.stat().st_size > 100_000
    shots = _screenshots(html, tmp_path, BUDGETS_MS)
    for budget, img in zip(BUDGETS_MS, shots, strict=True):
        # not blank: the grid, the sky gradient, the vehicle and the paths give many colours
        assert img.std() > 10.0
        assert len(np.unique(img.reshape(-1, 3), axis=0)) > 200
        # the vehicle's dark rotor discs are drawn (no dark pixels in an empty scene)
        assert (img.max(axis=2) < 60).sum() > 50
        # the marker is drawn, and its stem's foot (the vehicle) sits at the image centre: the
        # chase view keeps the vehicle in the middle while it climbs ~1.4 m in a view ~2.4 m tall
        foot_x, foot_y = _marker_foot(img, budget)
        assert abs(foot_x - WIDTH / 2) < 0.06 * WIDTH, (budget, foot_x, foot_y)
        assert abs(foot_y - HEIGHT / 2) < 0.06 * HEIGHT, (budget, foot_x, foot_y)
    # ... and the replay did play: the scene around the centred vehicle moved between the shots
    moved = np.abs(shots[0] - shots[-1]).max(axis=2) > 30
    assert moved.mean() > 0.005


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed")
def test_replay_window_of_a_total_loss_shows_the_spin_in_view(tmp_path, capsys):
    """A total loss of rotor 1 at 1 s in ``am-hover-fault`` (2 m up, perfect FDD, the
    reduced-attitude switch): the replay of 2-4 s (the relaxed hover spins at about 19 rad/s)
    starts its chase view on the vehicle, not 2 m off it (a first pose away from the origin was
    once added to the camera's offset), and the heading vane on the marker points another way
    in each of three shots 0.15 s apart while the vehicle stays centred."""
    run = tmp_path / "run"
    argv = ["fly", "am-hover-fault", "--fault", "1:total@1", "--fdd", "perfect",
            "--reduced-attitude", "--duration", "4", "--out", str(run), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    html = tmp_path / "spin.html"
    assert main(["replay", str(run), "--from", "2", "--to", "4", "--html", str(html),
                 "--no-wait"]) == 0  # fmt: skip
    assert "replaying" in capsys.readouterr().out
    budgets = (1200, 1350, 1500)
    shots = _screenshots(html, tmp_path, budgets)
    vanes = []
    for budget, img in zip(budgets, shots, strict=True):
        foot_x, foot_y = _marker_foot(img, budget)
        assert abs(foot_x - WIDTH / 2) < 0.06 * WIDTH, (budget, foot_x, foot_y)
        assert abs(foot_y - HEIGHT / 2) < 0.06 * HEIGHT, (budget, foot_x, foot_y)
        ys, xs = np.nonzero(_magenta(img))
        top = (xs[ys == ys.min()].mean(), ys.min())  # the ball's top: the same at any heading
        cy, cx = np.nonzero(_cyan(img))
        near = (np.abs(cx - top[0]) < 60) & (np.abs(cy - top[1]) < 40)  # not the world axes
        cy, cx = cy[near], cx[near]
        if len(cy) > 20:  # the vane can hide behind the ball
            vanes.append((cx.mean() - top[0], cy.mean() - top[1]))
    assert len(vanes) >= 2, "the heading vane is not drawn"
    vanes = np.array(vanes)
    moved = max(np.hypot(*(a - b)) for a, b in itertools.combinations(vanes, 2))
    # the vane's middle is 0.15 m from the ball's centre, ~19 px at the chase distance
    assert moved > 6.0, vanes
