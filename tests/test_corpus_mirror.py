"""Damaged and adversarial inputs for ``kneeopt mirror``, each run through the CLI in-process.

Each case is refused (exit 1, one stderr line ``kneeopt mirror: error: ...`` naming what was damaged,
after at most kneeopt's own one-line warnings, no traceback, no output file left) or, where the input is
valid after all, handled correctly (exit 0, and the written file is the mirror: mirroring it back gives
the input's numbers).
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from helpers import assert_one_error_line

from kneeopt.cli import main
from kneeopt.model import load_mechanism, mirror_mechanism

ROOT = Path(__file__).resolve().parents[1]
SPH_URDF = ROOT / "urdf" / "ciszkiewicz2014_spherical.urdf"
SPH = SPH_URDF.read_text()
FEIKES = (ROOT / "urdf" / "feikes2003.urdf").read_text()
BINARY = bytes(range(256)) * 4


@dataclass
class Case:
    cid: str
    build: Callable[[Path], list[str]]  # tmp -> argv after "mirror"
    expect: tuple[str, ...] = ()  # substrings of the error line
    ok: Callable[[Path, str], None] | None = None  # the input was valid: check the written file


CASES: list[Case] = []


def put(tmp: Path, name: str, content: str | bytes) -> str:
    p = tmp / name
    if isinstance(content, bytes):
        p.write_bytes(content)
    else:
        p.write_text(content)
    return str(p)


def refused(cid: str, content: str | bytes, *expect: str) -> None:
    CASES.append(Case(cid, lambda t, c=content: [put(t, "in.urdf", c), "--out", str(t / "out.urdf")], expect))


def _same_numbers(a_path: Path, b) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = load_mechanism(a_path)
    for n, p in a.parameters.items():
        assert abs(p.value - b.parameters[n].value) < 1e-12, n


def mirrored_back(source: Callable[[Path], Path]) -> Callable[[Path, str], None]:
    """The check of a valid input: the written file, mirrored back, has the input's numbers."""
    def check(tmp: Path, out: str) -> None:
        written = tmp / "out.urdf"
        assert "wrote" in out and written.is_file()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            back = mirror_mechanism(load_mechanism(written))
        _same_numbers(source(tmp), back)
    return check


# --------------------------------------------------------------------------- the file itself

refused("binary", BINARY, "UTF-8")
refused("empty", "", "in.urdf")
refused("plain_text", "not a mechanism\n", "XML")
refused("truncated", SPH[: len(SPH) // 2], "XML")
refused("root_not_robot", SPH.replace("<robot", "<robt", 1).replace("</robot>", "</robt>"), "robt")
refused("point_nan", SPH.replace('xyz="0.0178 -0.0038 -0.0007"', 'xyz="nan -0.0038 -0.0007"'), "xyz")
refused("closure_unknown_kind", SPH.replace('type="distance" point1="A1"', 'type="rope" point1="A1"'), "rope")
refused("side_sideways", SPH.replace('side="right"', 'side="up"'), "side='up'")
refused("bone_left_handed", FEIKES.replace('side="right">', 'side="right">\n    <bone link="tibia" anterior="x" '
                                           'proximal="y" lateral="-z"/>'), "left-handed")
refused("normal_zero", FEIKES.replace('normal="0 1 0"', 'normal="0 0 0"', 1), "normal")
refused("tilted_mesh", FEIKES.replace('<link name="tibia"/>', '<link name="tibia"><visual><geometry><mesh '
                                      'filename="t.stl"/></geometry></visual></link>').replace(
    'side="right">', 'side="right">\n    <bone link="tibia" anterior="0.8 0 -0.6" proximal="y" lateral="0.6 0 0.8"/>'),
    "a mesh cannot be mirrored")
refused("visual_origin_two_numbers", FEIKES.replace('<link name="tibia"/>', '<link name="tibia"><visual><origin '
                                                    'xyz="0 0"/><geometry><box size="1 1 1"/></geometry></visual></link>'),
        "standard URDF part")
CASES.append(Case("missing_file", lambda t: [str(t / "nowhere.urdf"), "--out", str(t / "out.urdf")], ("nowhere.urdf",)))
CASES.append(Case("input_is_folder", lambda t: [str(t), "--out", str(t / "out.urdf")], ()))

# --------------------------------------------------------------------------- the output path

CASES.append(Case("out_is_folder", lambda t: [str(SPH_URDF), "--out", str(t)], ("is a folder",)))
CASES.append(Case("out_empty", lambda t: [str(SPH_URDF), "--out", ""], ("--out is empty",)))
CASES.append(Case("out_under_a_file", lambda t: [str(SPH_URDF), "--out", str(Path(put(t, "f.txt", "x")) / "o.urdf")],
                  ("is a file",)))

# --------------------------------------------------------------------------- valid after all


def _copy(name: str, text: str) -> Callable[[Path], Path]:
    def make(tmp: Path) -> Path:
        return Path(put(tmp, name, text))
    return make


def ok(cid: str, make: Callable[[Path], Path], extra_check: Callable[[Path], None] | None = None) -> None:
    def check(tmp: Path, out: str) -> None:
        mirrored_back(make)(tmp, out)
        if extra_check is not None:
            extra_check(tmp)
    CASES.append(Case(cid, lambda t: [str(make(t)), "--out", str(t / "out.urdf")], ok=check))


def _side_is(side: str) -> Callable[[Path], None]:
    def check(tmp: Path) -> None:
        assert load_mechanism(tmp / "out.urdf").anatomy.side == side
    return check


NO_BONES = FEIKES.replace(' femur="femur" tibia="tibia" side="right"', "")
ok("no_bones_named", _copy("in.urdf", NO_BONES), _side_is("left"))  # the assumed right knee, declared left
ok("already_left", _copy("in.urdf", FEIKES.replace('side="right"', 'side="left"')), _side_is("right"))
ALIGNED_MESH = FEIKES.replace('<link name="tibia"/>', '<link name="tibia"><visual><origin xyz="0 -0.1 0.02" rpy="0.1 0 0"/>'
                              '<geometry><mesh filename="t.stl" scale="2 2 2"/></geometry></visual></link>')


def _mesh_scaled(tmp: Path) -> None:
    assert 'scale="2 2 -2"' in (tmp / "out.urdf").read_text()


ok("mesh_on_an_aligned_link", _copy("in.urdf", ALIGNED_MESH), _mesh_scaled)
ok("comments_and_blank_lines", _copy("in.urdf", SPH.replace("<kneeopt", "<!-- a comment -->\n\n  <kneeopt")))


def _deep_out(tmp: Path) -> list[str]:
    return [str(SPH_URDF), "--out", str(tmp / "a" / "b" / "out.urdf")]


def _deep_out_check(tmp: Path, out: str) -> None:
    written = tmp / "a" / "b" / "out.urdf"
    assert written.is_file()
    _same_numbers(SPH_URDF, mirror_mechanism(load_mechanism(written)))


CASES.append(Case("out_in_new_folders", _deep_out, ok=_deep_out_check))


def _in_place(tmp: Path) -> list[str]:
    p = put(tmp, "in.urdf", SPH)
    return [p, "--out", p]


def _in_place_check(tmp: Path, out: str) -> None:
    once = load_mechanism(tmp / "in.urdf")
    assert once.anatomy.side == "left"
    _same_numbers(SPH_URDF, mirror_mechanism(once))


CASES.append(Case("out_is_the_input", _in_place, ok=_in_place_check))


# --------------------------------------------------------------------------- the test


def run(c: Case, tmp: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    argv = ["mirror", *c.build(tmp)]
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own refusals
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("c", CASES, ids=[c.cid for c in CASES])
def test_damaged_mirror_input(c: Case, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    before = sorted(os.listdir(tmp_path))
    code, out, err = run(c, tmp_path, capsys)
    assert "Traceback" not in err
    if c.ok is not None:
        assert code == 0, err
        c.ok(tmp_path, out)
        return
    assert_one_error_line("mirror", code, out, err, c.expect)
    assert not (tmp_path / "out.urdf").exists()
    leftovers = sorted(set(os.listdir(tmp_path)) - set(before) - {"in.urdf", "f.txt"})
    assert leftovers == [], leftovers


def test_corpus_size():
    assert len(CASES) >= 10
    assert sum(c.ok is None for c in CASES) >= 10
    assert len({c.cid for c in CASES}) == len(CASES)
    assert np.all([c.cid for c in CASES])
