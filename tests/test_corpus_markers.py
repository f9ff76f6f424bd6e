"""A corpus of damaged and adversarial inputs of the 'markers' kind, run through the CLI in-process.

The inputs are made from a small synthetic subject (:mod:`kneeopt.kinds.markers.synthetic`: a 4-frame static
trial and a 6-frame walk of a hinge-knee leg, in mm), written as TRC or C3D with a marker set and a problem file.
Each case is judged as ``tests/test_bad_inputs.py`` judges its own (its ``test_damaged_input``): refused with one
``kneeopt <cmd>: error:`` line that names the file, marker or key, exit 1 and no traceback; or, where the damage
leaves a valid input, exit 0 and the same answer as the undamaged input (the knee's six Grood-Suntay values of
every frame to 1e-7 rad and m, the marker RMS to 1e-4 mm). The issue's own cases are also run on 40 frames of the
real JAM walk and 20 of its static trial (marked ``shared_data``).
"""

from __future__ import annotations

import json
from collections import Counter
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
import test_bad_inputs as bad
from test_bad_inputs import Case
from test_markers_io import trc_text

from kneeopt.kinds.markers.kind import scale_knee
from kneeopt.kinds.markers.synthetic import LANDMARKS, LINKS, synthetic_leg, synthetic_static, synthetic_walk
from kneeopt.leg.build import hinge_knee_text
from kneeopt.model import parse_mechanism
from kneeopt.motion import Motion

ROOT = Path(__file__).resolve().parents[1]
SPHERICAL = ROOT / "urdf" / "ciszkiewicz2014_spherical.urdf"
N_WALK = 6
#: the answer's tolerances: Grood-Suntay values [rad, m] and the marker RMS [mm]
TOL_GS = 1e-7
TOL_RMS_MM = 1e-4


@lru_cache(maxsize=1)
def subject() -> dict:
    """The synthetic subject's static trial and walk [mm], their labels, and the marker set's text."""
    sl = synthetic_leg(hinge_knee_text(), "hinge")
    _, walk, _ = synthetic_walk(sl, N_WALK)
    static = synthetic_static(4)
    lm = "\n".join(f"{k} = {json.dumps(v)}" for k, v in LANDMARKS.items())
    mk = "\n".join(f'"{m}" = {{ link = "{ln}" }}' for m, ln in LINKS.items())
    return {"static": (list(static.labels), static.positions * 1e3), "walk": (list(walk.labels), walk.positions * 1e3),
            "ms": f'side = "right"\n[segments]\nright_foot = 3\n[landmarks]\n{lm}\n[markers]\n{mk}\n'}


def rows(P_mm, scale=1.0):
    return [[None if not np.isfinite(v) else round(float(v) * scale, 7) for v in p.reshape(-1)] for p in P_mm]


def trc(which="walk", units="mm", scale=1.0, labels=None, P=None, **kw) -> str:
    """A TRC text of the static trial or the walk, its numbers times ``scale``, declaring ``units``."""
    lb, P0 = subject()[which]
    return trc_text(labels or lb, rows(P0 if P is None else P, scale), units=units, **kw)


def c3d(path: Path, which="walk", units="mm", scale=1.0) -> None:
    import ezc3d

    lb, P = subject()[which]
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = np.array([100.0])
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(lb)
    c["parameters"]["POINT"]["UNITS"]["value"] = [units]
    pts = np.ones((4, len(lb), len(P)))
    pts[:3] = np.transpose(P * scale, (2, 1, 0))
    c["data"]["points"] = pts
    c.write(str(path))


def problem(trial="trial.trc", static="static.trc", knee="hinge", extra="", static_extra="", knee_extra="",
            ms="ms.toml") -> str:
    return (f'kind = "markers"\ntrial = "{trial}"\nmarker_set = "{ms}"\n{extra}\n[static]\ntrial = "{static}"\n'
            f'{static_extra}\n[knee]\nmechanism = "{knee}"\n{knee_extra}\n')


def write_inputs(tmp: Path, *, walk: str | None = None, static: str | None = None, ms: str | None = None,
                 prob: str | None = None, files: dict | None = None) -> Path:
    """The undamaged inputs in ``tmp``, each replaced where given; returns the problem file."""
    (tmp / "trial.trc").write_text(trc("walk") if walk is None else walk)
    (tmp / "static.trc").write_text(trc("static") if static is None else static)
    (tmp / "ms.toml").write_text(subject()["ms"] if ms is None else ms)
    for name, content in (files or {}).items():
        if callable(content):
            content(tmp / name)
        elif isinstance(content, bytes):
            (tmp / name).write_bytes(content)
        else:
            (tmp / name).write_text(content)
    p = tmp / "p.toml"
    p.write_text(problem() if prob is None else prob)
    return p


def solve_argv(tmp: Path, p: Path) -> list[str]:
    return ["solve", str(p), "--out", str(tmp / "out"), "--quiet"]


@lru_cache(maxsize=1)
def baseline() -> tuple[np.ndarray, float]:
    """The undamaged input's answer: Grood-Suntay (n, 6) and marker RMS [mm]."""
    import atexit
    import shutil
    import tempfile

    from kneeopt.cli import main

    tmp = Path(tempfile.mkdtemp(prefix="kneeopt_corpus_markers_"))
    atexit.register(shutil.rmtree, tmp, ignore_errors=True)
    assert main(solve_argv(tmp, write_inputs(tmp))) == 0
    return answer(tmp)


def answer(tmp: Path) -> tuple[np.ndarray, float]:
    r = json.loads((tmp / "out" / "result.json").read_text())
    assert r["status"] == "solved" and r["frames"]["solved"] == N_WALK, r["status"]
    return Motion.from_csv(tmp / "out" / "motion.csv").grood_suntay(), float(r["marker_rms_mm"])


def same_answer(tmp: Path, stdout: str, tol_gs: float = TOL_GS, tol_rms_mm: float = TOL_RMS_MM) -> None:
    gs, rms = answer(tmp)
    gs0, rms0 = baseline()
    np.testing.assert_allclose(gs, gs0, rtol=0, atol=tol_gs)
    assert abs(rms - rms0) < tol_rms_mm


def same_answer_float32(tmp: Path, stdout: str) -> None:
    """A C3D file stores float32: positions near 1.2 m keep 1e-7 m, so the knee's angles agree to some 1e-6 rad
    (over segments of 0.1 to 0.4 m); compared to 1e-5 rad and m, the RMS to 1e-3 mm."""
    same_answer(tmp, stdout, 1e-5, 1e-3)


CASES: list[Case] = []


def solve_case(cid, *expect, ok=None, **inputs):
    def build(tmp, _inputs=inputs):
        return solve_argv(tmp, write_inputs(tmp, **{k: (v() if callable(v) else v) for k, v in _inputs.items()}))

    CASES.append(Case(cid, "solve", build, expect, ok))


def markers_case(cid, content, *expect, ok=None, marker_set=None):
    def build(tmp):
        p = tmp / "f.trc"
        p.write_text(content())
        argv = ["markers", str(p)]
        if marker_set is not None:
            (tmp / "ms.toml").write_text(marker_set())
            argv += ["--marker-set", str(tmp / "ms.toml")]
        return argv

    CASES.append(Case(cid, "markers", build, expect, ok))


def edit(which: str, fn):
    """A TRC text of ``which`` with its lines changed by ``fn(lines) -> lines``."""
    return lambda: "\n".join(fn(trc(which).splitlines())) + "\n"


def header(key: str, value: str):
    def fn(lines):
        keys = lines[1].split("\t")
        vals = lines[2].split("\t")
        vals[keys.index(key)] = value
        lines[2] = "\t".join(vals)
        return lines

    return fn


def nan_columns(which: str, *labels: str):
    lb, P = subject()[which]
    Q = P.copy()
    for m in labels:
        Q[:, lb.index(m)] = np.nan
    return lambda: trc(which, P=Q)


def without(which: str, *labels: str):
    lb, P = subject()[which]
    keep = [i for i, m in enumerate(lb) if m not in labels]
    return lambda: trc(which, labels=[lb[i] for i in keep], P=P[:, keep])


def with_extra_nan_marker(which: str):
    lb, P = subject()[which]
    Q = np.concatenate([P, np.full((len(P), 1, 3), np.nan)], axis=1)
    return lambda: trc(which, labels=lb + ["EXTRA"], P=Q)


def ms_edit(old: str, new: str):
    def fn():
        text = subject()["ms"]
        assert old in text, old
        return text.replace(old, new, 1)

    return fn


def ms_append(extra: str):
    return lambda: subject()["ms"] + extra


def knee_in_mm(path: Path) -> None:
    _, big = scale_knee(parse_mechanism(SPHERICAL.read_text(), "spherical"), 1000.0)
    from kneeopt.model.urdf import mechanism_to_urdf

    path.write_text(mechanism_to_urdf(big))


# ---------------------------------------------------------------- units a person gets wrong
solve_case("trial_declares_m_holding_mm", "trial.trc", "(m)", "is the file in mm rather than m?",
           walk=lambda: trc("walk", units="m"))
solve_case("static_declares_m_holding_mm", "static.trc", "(m)", "is the file in mm rather than m?",
           static=lambda: trc("static", units="m"))
solve_case("both_declare_m_holding_mm", "static.trc", "mm rather than m",
           walk=lambda: trc("walk", units="m"), static=lambda: trc("static", units="m"))
solve_case("static_declares_mm_holding_m", "static.trc", "(mm)", "is the file in m rather than mm?",
           static=lambda: trc("static", scale=1e-3))
solve_case("trial_declares_mm_holding_m", "trial.trc", "(mm)", "is the file in m rather than mm?",
           walk=lambda: trc("walk", scale=1e-3))
solve_case("static_declares_mm_holding_cm", "static.trc", "thigh", "cm rather than mm",
           static=lambda: trc("static", scale=0.1))
solve_case("trial_declares_mm_holding_cm", "trial.trc", "(mm), the middle_pelvis markers lie", "on the leg calibrated on", "cm rather than mm",
           walk=lambda: trc("walk", scale=0.1))
solve_case("trial_declares_cm_holding_mm", "trial.trc", "(cm)", "mm rather than cm",
           walk=lambda: trc("walk", units="cm"))
solve_case("trial_declares_m_beside_static_in_mm_c3d", "trial.c3d", "(m)", "mm rather than m",
           files={"trial.c3d": lambda p: c3d(p, units="m")}, prob=problem(trial="trial.c3d"))
solve_case("static_declares_dm_holding_mm_c3d", "static.c3d", "(dm)", "mm rather than dm",
           files={"static.c3d": lambda p: c3d(p, "static", units="dm")}, prob=problem(static="static.c3d"))
solve_case("trial_unit_not_a_length", "trial.trc", "furlong", walk=edit("walk", header("Units", "furlong")))
solve_case("knee_mechanism_in_mm", "knee_mm.urdf", "femur-to-tibia origin distance", "mm rather than m",
           files={"knee_mm.urdf": knee_in_mm}, prob=problem(knee="knee_mm.urdf"))
solve_case("knee_width_absurd_scales_the_knee_100_times", "scaled by 100", "femur-to-tibia origin distance",
           prob=problem(knee=str(SPHERICAL), knee_extra="epicondyle_width_mm = 1.0"))
solve_case("marker_position_mm_in_m", "ms.toml", "marker 'X'", "position_mm",
           ms=ms_append('"X" = { link = "right_upperleg", position_mm = [10.0, -2000.0, 40.0] }\n'))
solve_case("toe_marker_on_the_pelvis", "marker 'RMT1'", "middle_pelvis", "mid-ASIS",
           ms=lambda: subject()["ms"].replace("right_foot = 3", "right_foot = 2").replace(
               '"RMT1" = { link = "right_foot" }', '"RMT1" = { link = "middle_pelvis" }'))

# ---------------------------------------------------------------- frames
solve_case("frames_past_the_end", "p.toml", "'frames'", "[1, 9999]", "holds 6 frames (1 to 6)",
           prob=problem(extra="frames = [1, 9999]"))
solve_case("frames_all_past_the_end", "'frames'", "[8, 9]", "holds 6 frames",
           prob=problem(extra="frames = [8, 9]"))
solve_case("static_frames_past_the_end", "'static.frames'", "holds 4 frames",
           prob=problem(static_extra="frames = [1, 50]"))
solve_case("frames_from_zero", "'frames'", prob=problem(extra="frames = [0, 3]"))
solve_case("frames_reversed", "'frames'", prob=problem(extra="frames = [4, 2]"))
solve_case("frames_fractional", "'frames'", prob=problem(extra="frames = [1.5, 3]"))
solve_case("every_zero", "'every'", prob=problem(extra="every = 0"))
solve_case("trial_zero_frames", "trial.trc", "zero frames", walk=lambda: trc("walk", P=subject()["walk"][1][:0]))
solve_case("static_zero_frames", "static.trc", "zero frames", "static trial",
           static=lambda: trc("static", P=subject()["static"][1][:0]))
solve_case("trial_truncated", "trial.trc", "NumFrames=9", "truncated",
           walk=lambda: trc("walk", n_frames=9))
solve_case("static_more_rows_than_declared", "static.trc", "NumFrames=2", static=lambda: trc("static", n_frames=2))

# ---------------------------------------------------------------- markers missing, NaN, duplicated
solve_case("trial_heel_nan_in_every_frame", "trial.trc", "every one of the 6 frames", "right_foot", "RHEE",
           walk=nan_columns("walk", "RHEE"))
solve_case("trial_without_the_thigh_markers", "trial.trc", "every one of the 6 frames", "right_upperleg",
           "absent from the file", walk=without("walk", "RTH1", "RTH2", "RTH3", "RKNE"))
solve_case("trial_without_any_marker_of_the_set", "trial.trc", "none of the markers",
           walk=lambda: trc("walk", labels=[f"Q{i}" for i in range(len(subject()["walk"][0]))]))
solve_case("static_medial_epicondyle_nan", "static.trc", "medial_epicondyle", "RMKN",
           static=nan_columns("static", "RMKN"))
solve_case("static_without_the_medial_malleolus", "static.trc", "medial_malleolus", "RMAN",
           static=without("static", "RMAN"))
solve_case("static_without_a_tracked_marker", "static.trc", "marker 'RSH2'", static=without("static", "RSH2"))
solve_case("trial_duplicate_marker_names", "trial.trc", "RTH1", "more than once",
           walk=lambda: trc("walk", labels=[("RTH1" if m == "RTH2" else m) for m in subject()["walk"][0]]))
solve_case("trial_marker_with_one_coordinate", "trial.trc", "one or two of its three coordinates",
           walk=edit("walk", lambda ln: ln[:6] + ["\t".join(ln[6].split("\t")[:-2] + ["", ""])] + ln[7:]))
solve_case("trial_word_for_a_number", "trial.trc", "'RASI'", "'abc' is not a number",
           walk=edit("walk", lambda ln: ln[:7] + ["\t".join(ln[7].split("\t")[:2] + ["abc"] + ln[7].split("\t")[3:])]
                     + ln[8:]))
solve_case("trial_infinite_coordinate", "trial.trc", "infinite",
           walk=edit("walk", lambda ln: ln[:7] + ["\t".join(ln[7].split("\t")[:3] + ["inf"] + ln[7].split("\t")[4:])]
                     + ln[8:]))
solve_case("trial_time_goes_back", "trial.trc", "does not increase",
           walk=edit("walk", lambda ln: ln[:8] + ["\t".join(ln[8].split("\t")[:1] + ["0.0"] + ln[8].split("\t")[2:])]
                     + ln[9:]))
solve_case("trial_rate_zero", "trial.trc", "DataRate", walk=edit("walk", header("DataRate", "0")))
solve_case("trial_numframes_a_word", "trial.trc", "NumFrames", walk=edit("walk", header("NumFrames", "six")))
solve_case("static_not_a_marker_file", "static.trc", "not a TRC file", static=lambda: "hello\n" * 10)
solve_case("trial_c3d_junk", "trial.c3d", "not a readable C3D file", files={"trial.c3d": b"not a c3d" * 200},
           prob=problem(trial="trial.c3d"))

def swapped(a: str, b: str):
    """The walk with the labels of markers ``a`` and ``b`` exchanged (a labelling error of the capture)."""
    def text():
        lb = list(subject()["walk"][0])
        i, j = lb.index(a), lb.index(b)
        lb[i], lb[j] = lb[j], lb[i]
        return trc("walk", labels=lb)

    return text


# after the fit: markers that no leg fits
solve_case("trial_thigh_and_shank_labels_swapped", "trial.trc", "RMS", walk=swapped("RTH1", "RSH1"))
solve_case("trial_heel_and_toe_labels_swapped", "trial.trc", "RMS", walk=swapped("RHEE", "RMT1"))
solve_case("trial_left_and_right_asis_swapped", "trial.trc", "RMS", walk=swapped("RASI", "LASI"))

def glitch(which: str, frame: int, factor: float):
    lb, P = subject()[which]
    Q = P.copy()
    Q[frame] *= factor
    return lambda: trc(which, P=Q)


def gap(which: str, frame: int, label: str):
    lb, P = subject()[which]
    Q = P.copy()
    Q[frame, lb.index(label)] = np.nan
    return lambda: trc(which, P=Q)


solve_case("trial_one_frame_a_thousand_times_off", "trial.trc", "frame 4", "damaged sample", walk=glitch("walk", 3, 1000.0))

# ---------------------------------------------------------------- marker sets
solve_case("marker_set_absent_landmark", "static.trc", "medial_epicondyle", "RMKN2",
           ms=ms_edit('medial_epicondyle = "RMKN"', 'medial_epicondyle = "RMKN2"'))
solve_case("marker_weight_absurd", "ms.toml", "weight", "above the maximum 1000",
           ms=ms_edit('"RTH1" = { link = "right_upperleg" }', '"RTH1" = { link = "right_upperleg", weight = 1e12 }'))
solve_case("marker_weight_negative", "ms.toml", "weight", "below the minimum",
           ms=ms_edit('"RTH1" = { link = "right_upperleg" }', '"RTH1" = { link = "right_upperleg", weight = -1.0 }'))
solve_case("marker_weight_nan", "ms.toml", "weight", "finite",
           ms=ms_edit('"RTH1" = { link = "right_upperleg" }', '"RTH1" = { link = "right_upperleg", weight = nan }'))
solve_case("marker_weights_all_zero", "ms.toml", "weighs 0",
           ms=lambda: subject()["ms"].replace('" }\n', '", weight = 0.0 }\n'))
solve_case("marker_set_duplicate_marker", "ms.toml",
           ms=ms_append('"RTH1" = { link = "right_lowerleg" }\n'))
solve_case("marker_set_unknown_link", "ms.toml", "tibia_bone",
           ms=ms_edit('"RSH1" = { link = "right_lowerleg" }', '"RSH1" = { link = "tibia_bone" }'))
solve_case("marker_set_unknown_landmark_role", "ms.toml", "kneecap",
           ms=ms_edit("[landmarks]\n", '[landmarks]\nkneecap = "RKNE"\n'))

# ---------------------------------------------------------------- harmless damage: the same answer
solve_case("units_spelled_millimeters", ok=same_answer, walk=edit("walk", header("Units", "millimeters")))
solve_case("units_upper_case", ok=same_answer, static=edit("static", header("Units", "MM")))
solve_case("trial_really_in_cm", ok=same_answer, walk=lambda: trc("walk", units="cm", scale=0.1))
solve_case("static_really_in_m", ok=same_answer, static=lambda: trc("static", units="m", scale=1e-3))
solve_case("trial_as_c3d", ok=same_answer_float32, files={"trial.c3d": lambda p: c3d(p)}, prob=problem(trial="trial.c3d"))
solve_case("frames_exactly_the_trial", ok=same_answer, prob=problem(extra="frames = [1, 6]",
                                                                    static_extra="frames = [1, 4]"))
solve_case("extra_marker_nan_in_every_frame", ok=same_answer, walk=with_extra_nan_marker("walk"),
           static=with_extra_nan_marker("static"))
solve_case("crlf_line_ends", ok=same_answer, walk=lambda: trc("walk").replace("\n", "\r\n"))
solve_case("static_landmark_gap_in_one_frame", ok=same_answer, static=gap("static", 2, "RMKN"))
solve_case("static_of_one_frame", ok=same_answer, static=lambda: trc("static", P=subject()["static"][1][:1]))


# ---------------------------------------------------------------- kneeopt markers FILE [--marker-set]
def lists(*words):
    def check(tmp, stdout):
        for w in words:
            assert w in stdout, (w, stdout[-800:])

    return check


markers_case("markers_declares_m_holding_mm", lambda: trc("walk", units="m"), "f.trc", "(m)", "mm rather than m")
markers_case("markers_declares_mm_holding_m", lambda: trc("static", scale=1e-3), "f.trc", "m rather than mm")
markers_case("markers_duplicate_names", lambda: trc("walk", labels=["RASI"] * len(subject()["walk"][0])),
             "f.trc", "RASI", "more than once")
markers_case("markers_absent_landmarks_listed", lambda: trc("walk"),
             ok=lists("landmarks of the marker set absent from the file", "medial_epicondyle (RMKN)",
                      "medial_malleolus (RMAN)"),
             marker_set=lambda: subject()["ms"])
markers_case("markers_absent_tracked_marker_listed", without("walk", "RSH2"),
             ok=lists("marker set markers absent from the file: RSH2"), marker_set=lambda: subject()["ms"])
markers_case("markers_zero_frames_named", lambda: trc("walk", P=subject()["walk"][1][:0]),
             ok=lists("frames: 0", "the file holds zero frames"))
markers_case("markers_marker_set_damaged", lambda: trc("walk"), "ms.toml", "weight",
             marker_set=ms_edit('"RTH1" = { link = "right_upperleg" }',
                                '"RTH1" = { link = "right_upperleg", weight = "heavy" }'))


@pytest.mark.parametrize("c", CASES, ids=[c.cid for c in CASES])
def test_damaged_markers_input(c: Case, tmp_path, capsys):
    if c.ok is not None:
        baseline()  # solved before the case, outside its time limit
        capsys.readouterr()
    bad.test_damaged_input(c, tmp_path, capsys)


def test_baseline_is_the_synthetic_truth():
    """The undamaged input's answer is the subject's own knee: marker RMS of the TRC's rounding alone."""
    gs, rms = baseline()
    assert gs.shape == (N_WALK, 6) and rms < 1e-3
    assert np.ptp(np.degrees(gs[:, 0])) > 5  # the walk flexes the knee


def test_corpus_size_and_spread():
    n = Counter("ok" if c.ok else "refused" for c in CASES)
    assert len(CASES) >= 35 and n["ok"] >= 8 and n["refused"] >= 35
    assert len({c.cid for c in CASES}) == len(CASES)
    assert {c.command for c in CASES} == {"solve", "markers"}


# ---------------------------------------------------------------- the issue's cases on the real JAM captures
JAM_SET = ROOT / "data" / "jam_lenhart2015_markerset.toml"


def jam_cut(shared: Path, name: str, n: int, unit: str | None = None) -> str:
    """The first ``n`` frames of a JAM capture (TRC, mm), its header's unit replaced by ``unit``."""
    lines = (shared / "mocap" / name).read_text().splitlines()
    keys, vals = lines[1].split("\t"), lines[2].split("\t")
    vals[keys.index("NumFrames")] = str(n)
    if unit is not None:
        vals[keys.index("Units")] = unit
    lines[2] = "\t".join(vals)
    return "\n".join(lines[:6] + lines[6:6 + n]) + "\n"


def jam_case(cid, *expect, walk_unit=None, static_unit=None, walk_frames=40, extra="", argv=None, ok=None):
    def build(tmp, shared):
        (tmp / "walk.trc").write_text(jam_cut(shared, "jam_lenhart2015_overground_17.trc", walk_frames, walk_unit))
        (tmp / "static.trc").write_text(jam_cut(shared, "jam_lenhart2015_static1.trc", 20, static_unit))
        if argv is not None:
            return [a.replace("TMP", str(tmp)) for a in argv]
        p = tmp / "p.toml"
        p.write_text(problem(trial="walk.trc", ms=str(JAM_SET), extra=extra))
        return solve_argv(tmp, p)

    return Case(cid, "markers" if argv else "solve", build, expect, ok)


JAM_CASES = [
    jam_case("jam_walk_and_static_declare_m", "static.trc", "(m)", "mm rather than m", walk_unit="m", static_unit="m"),
    jam_case("jam_static_in_m_beside_walk_in_mm", "static.trc", "(m)", "mm rather than m", static_unit="m"),
    jam_case("jam_walk_in_m_beside_static_in_mm", "walk.trc", "(m)", "mm rather than m", walk_unit="m"),
    jam_case("jam_frames_1_9999_on_40_frames", "'frames'", "[1, 9999]", "holds 40 frames (1 to 40)",
             extra="frames = [1, 9999]"),
    jam_case("jam_walk_of_zero_frames", "walk.trc", "zero frames", walk_frames=0),
    jam_case("jam_markers_lists_the_landmarks_the_walk_lacks", argv=["markers", "TMP/walk.trc", "--marker-set",
                                                                     str(JAM_SET)],
             ok=lists("landmarks of the marker set absent from the file", "medial_epicondyle (R.Mkn)",
                      "medial_malleolus (R.Man)")),
]


@pytest.mark.shared_data
@pytest.mark.parametrize("c", JAM_CASES, ids=[c.cid for c in JAM_CASES])
def test_the_issues_cases_on_the_jam_captures(c: Case, shared_data, tmp_path, capsys):
    real = Case(c.cid, c.command, lambda tmp: c.build(tmp, shared_data), c.expect, c.ok)
    bad.test_damaged_input(real, tmp_path, capsys)
