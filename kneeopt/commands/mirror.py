"""``kneeopt mirror``: a mechanism reflected through its sagittal plane, the same knee of the other side."""

from __future__ import annotations

import argparse

from . import SubParsers


def register(sub: SubParsers) -> None:
    p = sub.add_parser(
        "mirror",
        help="write a mechanism's mirror: the same knee of the other side",
        description="Reflect MECH through its sagittal plane (the plane normal to the lateral axis of the bones' "
        "anatomical frames) and write the mirrored mechanism file to FILE: every point, joint origin and axis, "
        "contact normal and anatomical frame mirrored, link frames right-handed, side flipped. One-coordinate "
        "joints keep their coordinates (limits, couplings and drivers unchanged). Mirroring twice gives the file's "
        "numbers back.",
    )
    p.add_argument("mech", metavar="MECH", help="mechanism file (URDF with kneeopt closures)")
    p.add_argument("--out", required=True, metavar="FILE", help="the mirrored mechanism file to write")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..files import atomic_write_text, check_output_file
    from ..model import load_mechanism, mechanism_to_urdf, mirror_mechanism, parse_mechanism

    out = check_output_file(args.out)
    mech = load_mechanism(args.mech)
    mirrored = mirror_mechanism(mech)
    text = mechanism_to_urdf(mirrored)
    parse_mechanism(text, str(out))  # what is written reads back
    atomic_write_text(out, text)
    assert mech.anatomy is not None and mirrored.anatomy is not None  # set by Mechanism.__post_init__
    print(f"wrote {out}: a {mirrored.anatomy.side} knee, the mirror of {args.mech} (a {mech.anatomy.side} knee) "
          f"through its sagittal plane ({_count(len(mech.points), 'point')}, {_count(len(mech.joints), 'joint')}, "
          f"{_count(len(mech.closures), 'closure')})")
    return 0


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")
