"""The static HTML of the spherical knee renders and animates in a real, headless Chromium.

Needs Debian's ``chromium`` (``apt-get install -y chromium``; WebGL runs on SwiftShader).
Skips when it is absent, unless ``KNEEOPT_REQUIRE_BROWSER=1`` (CI), where it fails.
The browser runs with a new empty profile and every host name mapped to nothing: the
page must need no network.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from kneeopt.cli import main
from kneeopt.kinematics.sweep import sweep
from kneeopt.model import load_mechanism
from kneeopt.units import DEG
from kneeopt.viz.scene import empty_scene_html
from kneeopt.viz.viewer import Style

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parents[1]
URDF = ROOT / "urdf" / "ciszkiewicz2014_spherical.urdf"
SIZE = (800, 600)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--host-resolver-rules=MAP * ~NOTFOUND", "--hide-scrollbars", f"--window-size={SIZE[0]},{SIZE[1]}"]


@pytest.fixture(scope="module")
def chromium() -> str:
    exe = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)
    if exe is None:
        msg = "Debian's chromium is not installed (apt-get install -y chromium)"
        if os.environ.get("KNEEOPT_REQUIRE_BROWSER") == "1":
            pytest.fail(msg + "; KNEEOPT_REQUIRE_BROWSER=1 requires it")
        pytest.skip(msg)
    return exe


def screenshot(exe: str, html: Path, png: Path, profile: Path, budget_ms: int) -> np.ndarray:
    """Open ``html`` headless for ``budget_ms`` of virtual time and return the screenshot (h, w, 3) uint8."""
    from PIL import Image

    profile.mkdir(parents=True, exist_ok=False)  # a new, empty profile every time
    cmd = [exe, *FLAGS, f"--user-data-dir={profile}", f"--virtual-time-budget={budget_ms}",
           f"--screenshot={png}", html.resolve().as_uri()]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert png.exists(), f"chromium wrote no screenshot (exit {proc.returncode}): {proc.stderr[-2000:]}"
    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape[:2] == (SIZE[1], SIZE[0])
    return img.astype(int)


def colour_pixels(img: np.ndarray, rgb: int, tol: int = 25) -> int:
    target = np.array([(rgb >> 16) & 255, (rgb >> 8) & 255, rgb & 255])
    return int((np.abs(img - target).max(axis=2) <= tol).sum())


@pytest.fixture(scope="module")
def shots(chromium, tmp_path_factory):
    d = tmp_path_factory.mktemp("browser")
    mech = load_mechanism(URDF)
    res = sweep(mech, "delta", np.linspace(50, 80, 31) * DEG, find_intervals=False)
    csv = d / "sweep.csv"
    res.motion.to_csv(csv)
    knee = d / "knee.html"
    assert main(["show", str(URDF), "--motion", str(csv), "--html", str(knee)]) == 0
    still = d / "still.html"
    assert main(["show", str(URDF), "--html", str(still)]) == 0
    empty = d / "empty.html"
    empty.write_text(empty_scene_html())
    return {
        "empty": screenshot(chromium, empty, d / "empty.png", d / "p0", 1500),
        "early": screenshot(chromium, knee, d / "early.png", d / "p1", 300),
        "late": screenshot(chromium, knee, d / "late.png", d / "p2", 1500),
        "still_early": screenshot(chromium, still, d / "still_early.png", d / "p3", 300),
        "still_late": screenshot(chromium, still, d / "still_late.png", d / "p4", 1500),
    }


def test_knee_renders(shots):
    empty, knee = shots["empty"], shots["late"]
    differs = (np.abs(knee - empty).max(axis=2) > 30).mean()
    assert differs > 0.10, f"only {100 * differs:.1f} % of the view differs from the empty scene"


def test_mechanism_colours_present(shots):
    st = Style()
    for name, colour in (("fixed-body points", st.fixed_point), ("moving-body points", st.moving_point)):
        n_knee = colour_pixels(shots["late"], colour)
        n_empty = colour_pixels(shots["empty"], colour)
        assert n_knee >= 150 and n_empty < 20, f"{name} #{colour:06x}: {n_knee} pixels (empty scene {n_empty})"


def _changed(a, b) -> float:
    return float((np.abs(a - b).max(axis=2) > 30).mean())


def test_knee_animates(shots):
    moved = _changed(shots["late"], shots["early"])
    assert moved > 0.005, f"only {100 * moved:.2f} % of the view changed between 0.3 s and 1.5 s"
    # control: the same scene without a motion does not change over the same time
    still = _changed(shots["still_late"], shots["still_early"])
    assert still < 0.1 * moved, f"the still scene changed too ({100 * still:.2f} %): not an animation"


def test_still_scene_renders(shots):
    differs = _changed(shots["still_late"], shots["empty"])
    assert differs > 0.10
