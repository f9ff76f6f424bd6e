"""Fuzzing of kneeopt's readers with mutations of the shipped files (Hypothesis, derandomised).

Each example damages one shipped file (byte flips, truncation, deleted or duplicated lines,
numbers replaced by NaN, inf, huge, negative or text values, stray bytes) and reads it. A reader
may accept the damaged file or refuse it, but only with one of kneeopt's own errors
(:class:`~kneeopt.errors.KneeoptError`): never another exception.
"""

from __future__ import annotations

import atexit
import re
import shutil
import tempfile
import warnings
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from kneeopt.errors import KneeoptError
from kneeopt.io.sto import read_sto_motion
from kneeopt.kinds.estimation import read_parameter_table
from kneeopt.kinds.registry import load_problem
from kneeopt.model import load_mechanism
from kneeopt.motion import Motion

ROOT = Path(__file__).resolve().parents[1]
WORK = Path(tempfile.mkdtemp(prefix="kneeopt-fuzz-"))
atexit.register(shutil.rmtree, WORK, ignore_errors=True)

FUZZ = settings(max_examples=400, derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

NUMBER = re.compile(rb"-?\d+(\.\d+)?([eE][-+]?\d+)?")
REPLACEMENTS = [b"nan", b"NaN", b"inf", b"-inf", b"1e308", b"1e999", b"-1e300", b"-0.0366", b"0", b"", b"abc",
                b"1,2", b"0x10", b"1e-320", b"--1", b"\xff\xfe", b"\x00", b"\xc3\xa9", b'"', b"'", b"<", b"&", b"]",
                b"[", b"=", b"\t", b"\n", b"99999999999999999999999"]


#: mutation kinds, number replacements weighted most (they reach the readers' checks, not only the parser)
KINDS = ["number"] * 5 + ["delete_line", "duplicate_line", "swap_lines"] * 2 + ["flip", "insert", "truncate"]


@st.composite
def mutated(draw, original: bytes) -> bytes:
    """``original`` with one to three mutations."""
    data = bytearray(original)
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(KINDS))
        if kind == "flip" and data:
            i = draw(st.integers(0, len(data) - 1))
            data[i] ^= draw(st.integers(1, 255))
        elif kind == "truncate" and data:
            data = data[: draw(st.integers(len(data) // 4, len(data) - 1))]
        elif kind in ("delete_line", "duplicate_line", "swap_lines"):
            lines = bytes(data).split(b"\n")
            if len(lines) > 1:
                k = draw(st.integers(0, len(lines) - 1))
                if kind == "delete_line":
                    del lines[k]
                elif kind == "duplicate_line":
                    lines.insert(k, lines[k])
                else:
                    m = draw(st.integers(0, len(lines) - 1))
                    lines[k], lines[m] = lines[m], lines[k]
                data = bytearray(b"\n".join(lines))
        elif kind == "number":
            spans = [m.span() for m in NUMBER.finditer(bytes(data))]
            if spans:
                a, b = draw(st.sampled_from(spans))
                data[a:b] = draw(st.sampled_from(REPLACEMENTS))
        elif kind == "insert":
            i = draw(st.integers(0, len(data)))
            data[i:i] = draw(st.binary(min_size=1, max_size=8))
    return bytes(data)


def write(name: str, content: bytes) -> Path:
    p = WORK / name
    p.write_bytes(content)
    return p


def only_kneeopt_errors(read, path: Path):
    """Call ``read(path)``; anything but a success or a KneeoptError fails the test."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return read(path)
        except KneeoptError as exc:
            msg = str(exc)
            assert msg.strip(), "an error with no message"
            return None


URDFS = [(ROOT / "urdf" / n).read_bytes() for n in ("ciszkiewicz2014_spherical.urdf", "arredondo2019_rrpp_4sps.urdf")]


@FUZZ
@given(st.sampled_from([0, 1]).flatmap(lambda k: mutated(URDFS[k])))
@example(URDFS[0].replace(b'<link name="tibia"/>', b'<link name="tibia"/>\n stray text', 1))  # found: tail text
@example(URDFS[0].replace(b"spherical", b"sph\xe9rical", 1))  # found: a latin-1 byte
def test_urdf_reader(content):
    only_kneeopt_errors(load_mechanism, write("fuzz.urdf", content))


REF = (ROOT / "data" / "ciszkiewicz2014_reference20.csv").read_bytes()
SYN_WS = (ROOT / "data" / "arredondo2019_synthetic_workspace.csv").read_bytes()[:6000]


@FUZZ
@given(st.sampled_from([REF, SYN_WS]).flatmap(mutated))
@example(REF.replace(b"tibia", b"tibi\xe4", 1))  # found: a latin-1 byte
def test_motion_csv_reader(content):
    m = only_kneeopt_errors(Motion.from_csv, write("fuzz_motion.csv", content))
    if m is not None:  # what is accepted is a valid motion
        assert np.isfinite(m.poses).all()
        R = m.rotations
        assert np.abs(np.einsum("nji,njk->nik", R, R) - np.eye(3)).max() <= 1e-6
        assert (np.linalg.det(R) > 0).all()


PARAMS = (ROOT / "data" / "ciszkiewicz2014_parameters.csv").read_bytes()


@FUZZ
@given(mutated(PARAMS))
@example(b"\xff\xfe" + PARAMS)  # found: a byte-order mark of UTF-16
def test_table_reader(content):
    values = only_kneeopt_errors(lambda p: read_parameter_table(p, "estimated20_mm"), write("fuzz_params.csv", content))
    if values is not None:
        assert all(np.isfinite(v) for v in values.values())


def _sto_bytes() -> bytes:
    cols = ["time"] + [f"{b}_T{i}{j}" for b in ("femur", "tibia") for i in range(1, 5) for j in range(1, 5)]
    rows = []
    for k in range(5):
        a = np.radians(7.0 * k)
        Tf = np.eye(4)
        Tf[:3, 3] = [0.1, 0.9, 0.05]
        Tt = np.eye(4)
        Tt[:3, :3] = [[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]]
        Tt[:3, 3] = [0.1, 0.86, 0.05]
        rows.append("\t".join(repr(float(v)) for v in [0.01 * k, *Tf.reshape(-1), *Tt.reshape(-1)]))
    head = f"nColumns={len(cols)}\nnRows=5\nDataType=double\nversion=3\nendheader\n"
    return (head + "\t".join(cols) + "\n" + "\n".join(rows) + "\n").encode()


STO = _sto_bytes()


@FUZZ
@given(mutated(STO))
@example(STO.replace(b"DataType", b"D\xf6taType", 1))  # found: a latin-1 byte
def test_sto_reader(content):
    m = only_kneeopt_errors(lambda p: read_sto_motion(p, "femur", "tibia"), write("fuzz.sto", content))
    if m is not None:
        assert np.isfinite(m.poses).all()
        assert np.linalg.norm(m.translations, axis=1).max() <= 0.5


def _problem_bytes(name: str) -> bytes:
    text = (ROOT / "problems" / name).read_text()
    return text.replace('"../urdf/', f'"{ROOT}/urdf/').replace('"../data/', f'"{ROOT}/data/').encode()


PROBLEMS = [_problem_bytes(n) for n in ("ciszkiewicz2014_estimate20.toml", "arredondo2019_synthetic.toml")]


@FUZZ
@given(st.sampled_from([0, 1]).flatmap(lambda k: mutated(PROBLEMS[k])))
@example(PROBLEMS[0].replace(b"section", b"secci\xf3n", 1))  # found: a latin-1 byte
@example(PROBLEMS[0].replace(b"flexion_deg = [0, 10, 20, 30, 40, 50, 60, 70, 80]", b"flexion_deg = []"))  # found
def test_problem_reader(content):
    only_kneeopt_errors(load_problem, write("fuzz_problem.toml", content))


CAMERA = (b'{"camera_matrix": [[1800.0, 0, 1032.5], [0, 1800.0, 772.0], [0, 0, 1]], "dist_coeffs": [0.01, -0.02, 0, 0, '
          b'0.001], "image_size": [2064, 1544], "rms_px": 0.2, "per_image": [{"image": "a.png", "rms_px": 0.2}]}')


@FUZZ
@given(mutated(CAMERA))
def test_camera_reader(content):
    from kneeopt.measure.camera import Camera

    cam = only_kneeopt_errors(Camera.from_json, write("fuzz_camera.json", content))
    if cam is not None:
        assert np.isfinite(cam.camera_matrix).all() and cam.fx > 0 and cam.fy > 0
        assert min(cam.image_size) > 0


@FUZZ
@given(st.sampled_from(["chess:9x6:10mm", "charuco:7x5:10mm:7mm:4X4_50:0", "chess:7x4:1.5cm"]).flatmap(
    lambda spec: mutated(spec.encode())))
def test_board_spec_parser(content):
    from kneeopt.measure.boards import Board

    spec = content.decode("utf-8", "replace")
    board = only_kneeopt_errors(lambda _: Board.parse(spec), None)
    if board is not None:
        assert board.n_corners >= 4
