"""Sensitivity: seed Eq. 2.21-2.22 by perturbation, and the analytic matrix against it."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from kneeopt.cli import main
from kneeopt.kinds.estimation import load_estimation
from kneeopt.kinds.estimation.sensitivity import sensitivity_analysis

ROOT = Path(__file__).resolve().parents[1]


def test_linear_sensitivity_predicts_small_perturbations():
    spec = load_estimation(ROOT / "problems" / "ciszkiewicz2014_estimate20.toml")
    res = sensitivity_analysis(spec, delta_mm=0.01, against_nominal=True)
    for r in res.rows:
        mean = 0.5 * (r.sigma_plus_percent + r.sigma_minus_percent)
        assert abs(mean - r.sigma_linear_percent) <= 1e-3 * r.sigma_linear_percent + 1e-12
    # the spherical pair's centre is identifiable, the motion leaves a null space among the rest
    s = res.singular_values
    assert s[0] > 0.1 and np.sum(s < 1e-10 * s[0]) >= 1
    # the seed's finding (Table 1): d22 dominates, a1_z and b1f_z are negligible
    order = [r.parameter for r in sorted(res.rows, key=lambda r: -r.sigma_linear_percent)]
    assert order[0] == "d22"
    assert set(order[-2:]) == {"a1_z", "b1f_z"}


def test_cli_sensitivity_csv(tmp_path):
    out = tmp_path / "s"
    assert main(["sensitivity", str(ROOT / "problems" / "ciszkiewicz2014_estimate20.toml"), "--out", str(out)]) == 0
    lines = (out / "sensitivity.csv").read_text().splitlines()
    assert lines[0].startswith("parameter,sigma_plus_percent,sigma_minus_percent,sigma_percent")
    sig = [float(ln.split(",")[3]) for ln in lines[1:]]
    assert len(sig) == 20 and sig == sorted(sig, reverse=True)
    assert (out / "singular_values.csv").exists() and (out / "sensitivity_matrix.csv").exists()
