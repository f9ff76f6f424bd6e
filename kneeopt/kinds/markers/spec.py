"""The file spec of problem kind 'markers': a leg with a kneeopt knee fitted to a marker trial.

File format (TOML, mm and degrees; paths relative to the file, or ``shared:REL`` for the real
data folder)::

    kind = "markers"
    name = "jam_overground_spherical"     # optional
    trial = "shared:mocap/jam_lenhart2015_overground_17.trc"   # C3D or TRC
    marker_set = "jam_lenhart2015_markerset.toml"
    frames = [1, 515]                     # optional: first and last frame (1-based, inclusive; refused when
                                          # past the trial's end)
    every = 1                             # optional: fit every n-th frame

    [static]                              # the calibration trial
    trial = "shared:mocap/jam_lenhart2015_static1.trc"   # default: the trial itself
    frames = [1, 1204]                    # optional: the static frames averaged

    [knee]
    mechanism = "hinge"                   # "hinge", or a mechanism file (URDF with kneeopt closures)
    epicondyle_width_mm = 90.0            # optional: the width of the knee the mechanism was made for; the
                                          # mechanism is scaled by the subject's width (static trial) over it

    [mko]                                 # optional: how the frames are fitted
    method = "per_frame"                  # "per_frame" (default) or "whole_trial": one NLP over the frames
    smoothness = 1.0                      # whole_trial: weight per deg (rotations) or mm (translations) of the
                                          # configuration's second difference between consecutive frames
    window = 0                            # whole_trial: frames per NLP (0: every frame in one NLP)
    solver = "least_squares"              # per frame: "least_squares" (kneeopt.nlp.lsq, default) or "ipopt"

    [solver]                              # optional IPOPT settings (the shared reader)
    max_iter = 300
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ...nlp.problem import SolverOptions
from ..registry import Table
from ..settings import read_solver
from .markerset import MarkerSet, read_marker_set

#: IPOPT for one frame from the previous frame's solution: a small barrier parameter to start, the start point kept
DEFAULT_SOLVER = SolverOptions(max_iter=300, tol=1e-8, constr_viol_tol=1e-11,
                               extra={"mu_init": 1e-6, "warm_start_init_point": "yes"})


#: the solvers of one frame (``[mko] solver``): IPOPT, or the constrained least squares of :mod:`kneeopt.nlp.lsq`
FRAME_SOLVERS = ("ipopt", "least_squares")
DEFAULT_FRAME_SOLVER = "least_squares"


@dataclass(frozen=True)
class MarkersSpec:
    """A 'markers' problem, read and checked (frames 0-based, inclusive)."""

    name: str
    source: Path
    trial: Path
    marker_set: MarkerSet
    frames: tuple[int, int] | None
    every: int
    static: Path
    static_frames: tuple[int, int] | None
    knee: str  # 'hinge' or a path
    solver: SolverOptions
    knee_epicondyle_width_m: float | None = None
    method: str = "per_frame"
    smoothness: float = 1.0
    window: int = 0
    frame_solver: str = DEFAULT_FRAME_SOLVER


#: the ways of fitting the frames (``[mko] method``)
METHODS = ("per_frame", "whole_trial")


def _frames(t: Table, key: str) -> tuple[int, int] | None:
    if key not in t:
        return None
    v = t.numbers(key)
    if len(v) != 2 or any(x != int(x) for x in v) or v[0] < 1 or v[1] < v[0]:
        t.fail(key, f"must be [first, last], whole frame numbers from 1 with first <= last, got {v}")
    return int(v[0]) - 1, int(v[1]) - 1


def load_markers_table(t: Table, source: Path) -> MarkersSpec:
    name = t.get("name", str, Path(source).stem)
    trial = t.path_value("trial")
    ms_path = t.path_value("marker_set")
    assert trial is not None and ms_path is not None
    if not Path(ms_path).is_file():
        t.fail("marker_set", f"file {ms_path} not found")
    marker_set = read_marker_set(ms_path)
    frames = _frames(t, "frames")
    every = t.integer("every", 1, minimum=1)
    st = t.table("static")
    static = st.path_value("trial", trial)
    static_frames = _frames(st, "frames")
    st.done()
    kt = t.table("knee", required=True)
    mech = kt.require("mechanism", str)
    knee = "hinge" if mech == "hinge" else str(kt.path_value("mechanism"))
    width = kt.number("epicondyle_width_mm", None, minimum=1.0, maximum=1000.0)
    kt.done()
    mt = t.table("mko")
    method = mt.get("method", str, "per_frame", choices=METHODS)
    if method == "per_frame":
        for key in ("smoothness", "window"):
            if key in mt:
                mt.fail(key, "is a setting of method = 'whole_trial'")
    smoothness = mt.number("smoothness", 1.0, minimum=0.0, maximum=1e6)
    window = mt.integer("window", 0, minimum=0)
    if window == 1:
        mt.fail("window", "one frame per NLP has no second difference: give 0 (the whole trial) or 2 or more, "
                "or method = 'per_frame'")
    frame_solver = mt.get("solver", str, DEFAULT_FRAME_SOLVER, choices=FRAME_SOLVERS)
    mt.done()
    solver = read_solver(t.table("solver"), DEFAULT_SOLVER)
    return MarkersSpec(name, Path(source), Path(trial), marker_set, frames, every, Path(static or trial), static_frames,
                       knee, solver, None if width is None else width * 1e-3, method, smoothness, window,
                       frame_solver)
