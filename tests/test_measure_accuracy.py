"""The synthetic accuracy study (seed section 4.3): perpendicular steps are measured worse than parallel ones."""

import numpy as np
import pytest

from kneeopt.measure.accuracy import accuracy_study, astm_precision
from kneeopt.units import MM


def test_astm_precision_formulas():
    g = [np.array([1.0, 2.0, 3.0]), np.array([2.0, 3.0, 4.0]), np.array([0.0, 2.0, 4.0])]
    p = astm_precision(g)
    s_i = np.array([1.0, 1.0, 2.0])
    assert p["s_r"] == pytest.approx(np.sqrt(np.mean(s_i**2)))  # Eq. 4.13
    s_xbar = np.std([2.0, 3.0, 2.0], ddof=1)
    assert p["s_R"] == pytest.approx(np.sqrt(s_xbar**2 + p["s_r"] ** 2 * 2 / 3))  # Eq. 4.14
    assert p["s_R_astm"] == max(p["s_R"], p["s_r"]) and p["p"] == 3 and p["n"] == 3


def test_perpendicular_worse_than_parallel():
    st = accuracy_study(operators=2, repeats=1, calibration_images=6, seed=7)
    assert st.settings["failed_detections"] == 0
    for step in (0.2 * MM, 0.5 * MM):
        par, perp = st.trueness[("parallel", step)], st.trueness[("perpendicular", step)]
        assert perp[0] > 2.0 * par[0], (par, perp)
        assert par[0] < 0.02 * MM and perp[0] < 0.1 * MM
    assert 0 < st.precision["s_r"] < 0.05 * MM
    text = st.table_4_1() + st.table_4_2()
    assert "perpendicular" in text and "Repeatability" in text
