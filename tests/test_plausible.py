"""The plausibility checks of marker trials, legs and knees: their ranges, the values at the bounds, the unit they
suggest, and that each check refuses what it should and lets through what it should."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from kneeopt.errors import DataError
from kneeopt.io.markers import LENGTH_UNITS, MarkerTrial
from kneeopt.kinds.markers.calibrate import calibrate
from kneeopt.kinds.markers.checks import (
    check_cluster_scale,
    check_fit,
    check_not_all_short,
    check_trial_span,
    frame_range,
    frame_span_m,
    require_frames,
)
from kneeopt.kinds.markers.kind import scale_knee
from kneeopt.kinds.markers.markerset import MAX_WEIGHT, marker_set_from_table
from kneeopt.kinds.markers.synthetic import LANDMARKS, LINKS, STATIC, synthetic_marker_set, synthetic_static
from kneeopt.kinds.registry import ProblemFileError, Table
from kneeopt.leg.build import hinge_knee_text
from kneeopt.model import parse_mechanism
from kneeopt.plausible import (
    CLUSTER_RATIO,
    RANGES,
    UNIT_SCALE,
    ImplausibleError,
    canonical_unit,
    check_length,
    check_ratio,
    likely_units,
    mm_text,
    unit_for_range,
)

ROOT = Path(__file__).resolve().parents[1]
SPHERICAL = ROOT / "urdf" / "ciszkiewicz2014_spherical.urdf"
HINGE = parse_mechanism(hinge_knee_text(), "hinge")


def trial_of(P, unit="m", source="t.trc"):
    P = np.asarray(P, dtype=float)
    return MarkerTrial(tuple(f"M{i}" for i in range(P.shape[1])), P, 100.0, np.arange(len(P)) / 100.0, source, unit)


# --------------------------------------------------------------------------- the ranges and the unit they suggest


@pytest.mark.parametrize("name", sorted(RANGES))
def test_every_range_holds_its_bounds_and_refuses_beyond(name):
    r = RANGES[name]
    assert 0.0 <= r.low < r.high and r.reason and r.quantity
    assert r.holds(r.low) and r.holds(r.high) and r.holds(math.sqrt(max(r.low, 1e-6) * r.high))
    assert not r.holds(r.high * (1 + 1e-9)) and not r.holds(math.nan) and not r.holds(math.inf)
    if r.low > 0:
        assert not r.holds(r.low * (1 - 1e-9))
    check_length("f.trc", name, r.high, "m", name)  # at the bound: accepted
    with pytest.raises(ImplausibleError, match=r"^f\.trc: "):
        check_length("f.trc", name, r.high * (1 + 1e-6), "m", name)


def test_a_thousandfold_of_any_segment_range_is_refused():
    """The ranges of what a body can be are narrower than a factor of 1000: a thigh, shank or width read in the
    wrong one of mm and m always leaves its range."""
    for name in ("thigh", "shank", "epicondyles", "asis", "malleoli", "frame_span"):
        r = RANGES[name]
        assert r.high / max(r.low, 1e-12) < 1000, name
        for v in np.geomspace(r.low, r.high, 7):
            assert not r.holds(v * 1000) and not r.holds(v / 1000)


def test_the_issues_thigh_names_file_value_unit_and_the_likely_unit():
    with pytest.raises(ImplausibleError) as e:
        check_length("trial.trc", "thigh", 390.677, "m", "thigh")
    assert str(e.value) == ("trial.trc: thigh 390,677 mm with the unit it declares (m); a thigh (hip centre to knee "
                            "centre) is 150 to 750 mm: is the file in mm rather than m?")
    with pytest.raises(ImplausibleError, match=r"thigh 0\.391 mm .*\(mm\).*is the file in m rather than mm\?"):
        check_length("trial.trc", "thigh", 390.677e-6, "mm", "thigh")
    with pytest.raises(ImplausibleError, match=r"thigh 39\.1 mm .*is the file in cm rather than mm\?"):
        check_length("trial.trc", "thigh", 0.0390677, "mm", "thigh")
    # ten times too long in mm: no length unit explains it, so none is suggested
    with pytest.raises(ImplausibleError) as e:
        check_length("trial.trc", "thigh", 3.90677, "mm", "thigh")
    assert "rather than" not in str(e.value) and "3,907 mm" in str(e.value)


def test_unit_for_range_prefers_mm_and_m():
    r = RANGES["thigh"]
    assert unit_for_range(390.0, "m", r) == "mm"
    assert unit_for_range(39.0, "m", r) == "cm"
    assert unit_for_range(0.4, "m", r) is None  # already plausible in no other unit
    assert unit_for_range(0.0004, "meters", r) is None  # would be 0.4 mm... in no unit a thigh
    assert unit_for_range(0.0004, "mm", r) == "m"
    # a wide range that two units explain: mm and m before cm and dm
    assert unit_for_range(0.00105, "mm", RANGES["frame_span"]) == "m"
    assert unit_for_range(-1.0, "m", r) is None and unit_for_range(1.0, "furlong", r) is None


def test_likely_units_and_ratio_bounds():
    assert likely_units(1000.0, "m") == ["mm"] and likely_units(1e-3, "mm") == ["m"]
    assert likely_units(10.0, "cm") == ["mm"] and likely_units(0.1, "mm") == ["cm"]
    assert likely_units(10.0, "mm") == [] and likely_units(math.nan, "m") == []
    lo, hi = CLUSTER_RATIO
    check_ratio("t.trc", "x", lo, "m")
    check_ratio("t.trc", "x", hi, "m")
    with pytest.raises(ImplausibleError, match="is the file in mm rather than m"):
        check_ratio("t.trc", "the thigh markers lie", 998.0, "m", against="on the leg")
    with pytest.raises(ImplausibleError):
        check_ratio("t.trc", "x", lo * (1 - 1e-9), "m")
    with pytest.raises(ImplausibleError):
        check_ratio("t.trc", "x", hi * (1 + 1e-9), "m")


def test_units_agree_with_the_marker_readers():
    for spelling, scale in LENGTH_UNITS.items():
        u = canonical_unit(spelling)
        assert u is not None and UNIT_SCALE[u] == scale, spelling
    assert canonical_unit(" MM ") == "mm" and canonical_unit("inch") is None


def test_mm_text():
    assert mm_text(390.677) == "390,677" and mm_text(0.0125) == "12.5" and mm_text(0.00039) == "0.39"
    assert mm_text(0.05) == "50" and mm_text(math.inf) == "inf"


# --------------------------------------------------------------------------- trials


def test_frame_span_and_its_check():
    P = np.zeros((3, 3, 3))
    P[:, 1, 0] = 0.3  # 300 mm
    P[:, 2, 1] = 0.4  # 400 mm from M0, 500 mm from M1
    P[1, 2] = np.nan  # frame 2: only 300 mm
    assert frame_span_m(trial_of(P)) == pytest.approx(0.5)
    check_trial_span(trial_of(P))
    with pytest.raises(ImplausibleError, match=r"t\.trc: .*span.* 500,000 mm .*\(m\).*mm rather than m\?"):
        check_trial_span(trial_of(P * 1000))
    with pytest.raises(ImplausibleError, match=r"0\.5 mm .*\(mm\).*m rather than mm\?"):
        check_trial_span(trial_of(P / 1000, unit="mm"))
    lo, hi = RANGES["frame_span"].low, RANGES["frame_span"].high
    for span, ok in ((lo, True), (hi, True), (lo * 0.999, False), (hi * 1.001, False)):
        Q = np.zeros((1, 2, 3))
        Q[0, 1, 2] = span
        if ok:
            check_trial_span(trial_of(Q))
        else:
            with pytest.raises(ImplausibleError):
                check_trial_span(trial_of(Q))
    one = trial_of(np.zeros((4, 1, 3)) + 1e6)  # one marker: no span to judge
    assert frame_span_m(one) is None
    check_trial_span(one)


def test_zero_frames_and_frame_ranges():
    empty = trial_of(np.zeros((0, 2, 3)), source="empty.trc")
    with pytest.raises(DataError, match="empty.trc: the file holds zero frames, so it cannot be fitted"):
        require_frames(empty, "fitted")
    t = trial_of(np.zeros((40, 2, 3)), source="walk.trc")
    require_frames(t, "fitted")
    assert frame_range(Path("p.toml"), "frames", None, t) == (0, 39)
    assert frame_range(Path("p.toml"), "frames", (0, 39), t) == (0, 39)  # the last frame: accepted
    with pytest.raises(DataError, match=r"p\.toml: key 'frames': \[1, 41\] reaches past the end of walk\.trc, which "
                                        r"holds 40 frames \(1 to 40\)"):
        frame_range(Path("p.toml"), "frames", (0, 40), t)
    with pytest.raises(DataError, match=r"\[1, 9999\]"):
        frame_range(Path("p.toml"), "frames", (0, 9998), t)


def test_every_frame_short_of_markers_is_refused_before_work():
    ms = synthetic_marker_set()
    st = synthetic_static(3)
    check_not_all_short(st, ms, [0, 1, 2])
    P = st.positions.copy()
    thigh = [st.index(m) for m in ("RTH1", "RTH2")]
    P[:, thigh] = np.nan
    gappy = MarkerTrial(st.labels, P, 100.0, st.time_s, "gappy.trc")
    with pytest.raises(DataError, match=r"gappy\.trc: every one of the 3 frames to fit .* right_upperleg has 2 of "
                                        r"the 3 it needs; missing in every frame: RTH1, RTH2"):
        check_not_all_short(gappy, ms, [0, 1, 2])
    P[1, thigh] = st.positions[1, thigh]  # one frame left whole: the fit goes on and skips the others
    check_not_all_short(MarkerTrial(st.labels, P, 100.0, st.time_s, "gappy.trc"), ms, [0, 1, 2])


# --------------------------------------------------------------------------- the calibration


def test_calibration_sizes_at_the_bounds_of_the_unit():
    ms = synthetic_marker_set()
    st = synthetic_static(2)
    cal = calibrate(st, ms, HINGE)
    for k in ("thigh", "shank", "epicondyles", "asis", "malleoli"):
        assert RANGES[k].holds(cal.sizes_m[k]), k
    # the same numbers in cm read as mm: a thigh of some 40 mm
    cm = MarkerTrial(st.labels, st.positions / 10, 100.0, st.time_s, "static.trc", "mm")
    with pytest.raises(ImplausibleError, match=r"static\.trc: thigh [0-9.]+ mm .*\(mm\).*cm rather than mm\?"):
        calibrate(cm, ms, HINGE)
    m = MarkerTrial(st.labels, st.positions * 1000, 100.0, st.time_s, "static.trc", "m")
    with pytest.raises(ImplausibleError, match=r"static\.trc: thigh [0-9,]+ mm .*\(m\).*mm rather than m\?"):
        calibrate(m, ms, HINGE)


def test_a_knee_mechanism_in_mm_is_refused():
    knee = parse_mechanism(SPHERICAL.read_text(), str(SPHERICAL))
    ms = synthetic_marker_set()
    calibrate(synthetic_static(2), ms, knee)  # the knee as shipped: 20 mm between its origins
    _, big = scale_knee(knee, 1000.0)
    with pytest.raises(ImplausibleError, match=r"ciszkiewicz2014_spherical\.urdf \(scaled by 1000\): femur-to-tibia "
                                               r"origin distance .* mm with the unit it declares \(m\).*mm rather "
                                               r"than m\?"):
        calibrate(synthetic_static(2), ms, big)


def _marker_set(**markers):
    data = {"side": "right", "landmarks": LANDMARKS, "segments": {"right_foot": 3},
            "markers": {m: {"link": ln} for m, ln in LINKS.items()} | markers}
    return marker_set_from_table(Table(data, Path("ms.toml")))


def test_marker_reach():
    st = synthetic_static(2)
    calibrate(st, _marker_set(X={"link": "right_upperleg", "position_mm": [0.0, 500.0, 0.0]}), HINGE)
    with pytest.raises(ImplausibleError, match=r"ms\.toml: marker 'X': position_mm puts it 5,000 mm from the knee "
                                               r"centre of right_upperleg"):
        calibrate(st, _marker_set(X={"link": "right_upperleg", "position_mm": [0.0, 5000.0, 0.0]}), HINGE)
    # a toe marker put on the pelvis: a metre from mid-ASIS
    with pytest.raises(ImplausibleError, match=r"static: marker 'RMT1' of ms\.toml on middle_pelvis: distance from "
                                               r"mid-ASIS [0-9.,]+ mm"):
        calibrate(MarkerTrial(st.labels, st.positions, 100.0, st.time_s, "static"), _marker_set(
            RMT1={"link": "middle_pelvis"}), HINGE)


def test_marker_weights():
    _marker_set(X={"link": "right_upperleg", "weight": MAX_WEIGHT, "position_mm": [0.0, 100.0, 0.0]})
    with pytest.raises(ProblemFileError, match=r"key 'markers\.X\.weight': 1001 is above the maximum 1000"):
        _marker_set(X={"link": "right_upperleg", "weight": 1001.0, "position_mm": [0.0, 100.0, 0.0]})
    zero = {m: {"link": ln, "weight": 0.0} for m, ln in LINKS.items()}
    with pytest.raises(ProblemFileError, match="every marker weighs 0"):
        marker_set_from_table(Table({"side": "right", "landmarks": LANDMARKS, "markers": zero}, Path("ms.toml")))
    thigh0 = {m: {"link": ln, "weight": 0.0 if ln == "right_upperleg" else 1.0} for m, ln in LINKS.items()}
    with pytest.raises(ProblemFileError, match="every marker of right_upperleg .* weighs 0, but a frame needs 3"):
        marker_set_from_table(Table({"side": "right", "landmarks": LANDMARKS, "markers": thigh0}, Path("ms.toml")))


def test_cluster_scale_against_the_calibrated_leg():
    ms = synthetic_marker_set()
    st = synthetic_static(2)
    cal = calibrate(st, ms, HINGE)
    labels = list(LINKS)
    walk = st.subset(labels)
    check_cluster_scale(walk, cal.geometry.markers, st, cal.geometry.links)
    for factor, unit, hint in ((10.0, "cm", "mm rather than cm"), (0.1, "mm", "cm rather than mm"),
                               (1000.0, "m", "mm rather than m")):
        t = MarkerTrial(walk.labels, walk.positions * factor, 100.0, walk.time_s, "walk.trc", unit)
        with pytest.raises(ImplausibleError, match=rf"walk\.trc: with the unit it declares \({unit}\), the middle_pelvis markers lie [0-9.,]+ times as far apart as on the leg calibrated on .* {hint}\?"):
            check_cluster_scale(t, cal.geometry.markers, st, cal.geometry.links)
    # at the ratio's bounds: accepted
    for factor in (CLUSTER_RATIO[0] * (1 + 1e-9), CLUSTER_RATIO[1] * (1 - 1e-9)):
        t = MarkerTrial(walk.labels, walk.positions * factor, 100.0, walk.time_s, "walk.trc", "m")
        check_cluster_scale(t, cal.geometry.markers, st, cal.geometry.links)


# --------------------------------------------------------------------------- after the fit


def test_fit_checks_at_their_bounds():
    t = trial_of(np.zeros((4, 2, 3)), source="walk.trc")
    solved = np.ones(4, dtype=bool)
    rms_hi = RANGES["marker_rms"].high * 1e3  # mm
    check_fit(t, ["A", "B"], np.full((4, 2), rms_hi), solved, np.zeros((4, 3)))
    with pytest.raises(ImplausibleError, match=r"walk\.trc: the fit's marker RMS is 60\.1 mm"):
        check_fit(t, ["A", "B"], np.full((4, 2), rms_hi + 0.1), solved, None)
    # one marker off by 100.1 mm, the others on: the RMS over all passes, the marker's does not
    d = np.zeros((4, 8))
    d[:, 3] = RANGES["marker_rms_one"].high * 1e3
    check_fit(t, list("ABCDEFGH"), d, solved, None)
    d[:, 3] += 0.1
    with pytest.raises(ImplausibleError, match=r"marker 'D''s RMS over the fit is 100\.1 mm"):
        check_fit(t, list("ABCDEFGH"), d, solved, None)
    d[:, 3] = np.nan  # missing and unsolved frames do not count
    d[0] = 1e6
    check_fit(t, list("ABCDEFGH"), d, np.array([False, True, True, True]), None)
    tr = np.zeros((4, 3))
    tr[2] = [RANGES["knee_displacement"].high, 0.0, 0.0]
    check_fit(t, ["A"], np.zeros((4, 1)), solved, tr)
    tr[2, 1] = 0.001
    with pytest.raises(ImplausibleError, match="the knee's largest translation from the static pose is 150 mm"):
        check_fit(t, ["A"], np.zeros((4, 1)), solved, tr)


def test_static_positions_are_those_of_the_synthetic_subject():
    # the synthetic subject of the corpus is a body: every range holds for it
    P = np.array([STATIC[m] for m in STATIC])
    span = float(np.max(np.linalg.norm(P[:, None] - P[None], axis=2)))
    assert RANGES["frame_span"].holds(span)
