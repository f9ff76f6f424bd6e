"""The checks of a 'markers' problem before and after its fit: frames that exist, a body of a human's size.

Each refuses with one line naming the file, what it holds and what is valid (:mod:`kneeopt.plausible` for the
ranges). Before the expensive work: a trial with zero frames, ``frames`` past the trial's end, every frame to fit
short of markers, markers of a frame spanning more or less than a body (:func:`check_trial_span`); in the
calibration, the static trial's segment lengths and widths, the knee mechanism's translation at the static
flexion and every marker's distance to its segment; before the fit, the trial's marker distances on each segment
against the calibrated leg's (:func:`check_cluster_scale`, a trial in another unit than its static trial); after
it, the marker RMS (all markers and each) and the knee's translations from the static pose (:func:`check_fit`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from ...errors import DataError
from ...geometry.rotations import FloatArray
from ...io.markers import MarkerTrial
from ...plausible import (
    CLUSTER_PAIR_MIN_M,
    MARKER_REACH_MARGIN_M,
    RANGES,
    ImplausibleError,
    PlausibleRange,
    check_length,
    check_ratio,
    mm_text,
)
from .markerset import MarkerSet

#: frames a check on every frame samples at most (evenly over the trial)
SAMPLED_FRAMES = 100


def _sampled(n_frames: int) -> npt.NDArray[np.intp]:
    out: npt.NDArray[np.intp] = np.unique(
        np.linspace(0, n_frames - 1, min(n_frames, SAMPLED_FRAMES)).round().astype(np.intp))
    return out


def require_frames(trial: MarkerTrial, role: str) -> None:
    """Refuse a trial of zero frames (``role``: what it was to be, e.g. 'the trial to fit')."""
    if trial.n_frames == 0:
        raise DataError(f"{trial.source}: the file holds zero frames, so it cannot be {role}")


def frame_span_m(trial: MarkerTrial) -> float | None:
    """The median over (sampled) frames of the largest distance between two markers seen in the frame [m], with
    the file's declared unit; None when no frame holds two markers."""
    spans = []
    for f in _sampled(trial.n_frames):
        P = trial.positions[f]
        P = P[np.isfinite(P).all(axis=1)]
        if len(P) < 2:
            continue
        d = np.linalg.norm(P[:, None, :] - P[None, :, :], axis=2)
        spans.append(float(d.max()))
    return float(np.median(spans)) if spans else None


def check_trial_span(trial: MarkerTrial) -> None:
    """Refuse a trial whose markers, read with the unit it declares, span less or more in a frame than a body can
    (:data:`~kneeopt.plausible.RANGES` ``frame_span``)."""
    span = frame_span_m(trial)
    if span is not None:
        check_length(trial.source, "markers' span in a frame (median over frames)", span, trial.file_unit,
                     "frame_span")


def frame_range(spec_source: Path, key: str, frames: tuple[int, int] | None, trial: MarkerTrial) -> tuple[int, int]:
    """The 0-based first and last frame of ``frames`` (the problem file's ``key``, 0-based inclusive; None: the
    whole trial), refused when past the trial's end."""
    n = trial.n_frames
    if frames is None:
        return 0, n - 1
    first, last = frames
    if last >= n:
        raise DataError(f"{spec_source}: key '{key}': [{first + 1}, {last + 1}] reaches past the end of "
                        f"{trial.source}, which holds {n} frames (1 to {n})")
    return first, last


def check_not_all_short(trial: MarkerTrial, ms: MarkerSet, frames: Sequence[int] | npt.NDArray[np.int_]) -> None:
    """Refuse, before any work, a fit in which every frame to fit holds too few markers on some segment."""
    labels = [m.name for m in ms.markers if m.name in trial.labels]
    if not labels or not len(frames):
        return
    want = set(int(f) for f in frames)
    short = [s for s in trial.subset(labels).shortages(ms.segments(), ms.min_markers) if s.frame in want]
    if len({s.frame for s in short}) < len(want):
        return
    s = short[0]
    seg = ms.segments()[s.segment]
    absent = [m for m in seg if m not in trial.labels]
    never = [m for m in seg if m in trial.labels and not trial.visible()[:, trial.index(m)].any()]
    why = []
    if absent:
        why.append(f"absent from the file: {', '.join(absent)}")
    if never:
        why.append(f"missing in every frame: {', '.join(never)}")
    raise DataError(f"{trial.source}: every one of the {len(want)} frames to fit holds too few markers to place a "
                    f"segment, so none can be solved (frame {s.frame + trial.first_frame}: {s.segment} has "
                    f"{len(s.visible)} of the {s.needed} it needs{'; ' if why else ''}{'; '.join(why)})")


def check_segment_sizes(static: MarkerTrial, sizes_m: Mapping[str, float]) -> None:
    """Refuse a static trial whose thigh, shank or landmark widths (:data:`~kneeopt.plausible.RANGES`) no body has
    with the unit the file declares."""
    words = {"thigh": "thigh", "shank": "shank", "epicondyles": "epicondyle width", "asis": "inter-ASIS width",
             "malleoli": "malleolus width"}
    for key, what in words.items():
        if key in sizes_m:
            check_length(static.source, what, sizes_m[key], static.file_unit, key)


def check_knee_translation(knee_source: str, T_tibia_femur_anat: FloatArray, flexion_rad: float) -> None:
    """Refuse a knee mechanism whose femur's anatomical origin lies farther from its tibia's, at the static
    trial's flexion, than a knee allows (a mechanism file in mm read as metres)."""
    d = float(np.linalg.norm(np.asarray(T_tibia_femur_anat)[:3, 3]))
    check_length(knee_source, f"femur-to-tibia origin distance at the static flexion ({np.degrees(flexion_rad):.1f} "
                 "deg)", d, "m", "knee_translation")


def check_marker_reach(ms: MarkerSet, markers: Mapping[str, tuple[str, FloatArray]], sizes_m: Mapping[str, float],
                       static: MarkerTrial, from_static: Sequence[str]) -> None:
    """Refuse a marker that sits farther from its segment's origin than a marker of that segment can: the thigh's
    and the shank's within their length and :data:`~kneeopt.plausible.MARKER_REACH_MARGIN_M`, the pelvis's and the
    foot's within :data:`~kneeopt.plausible.RANGES` ``marker_reach_end``."""
    pelvis, thigh, shank, foot = ("middle_pelvis", f"{ms.side}_upperleg", f"{ms.side}_lowerleg", f"{ms.side}_foot")
    limb = {thigh: sizes_m.get("thigh"), shank: sizes_m.get("shank")}
    origin = {pelvis: "mid-ASIS", thigh: "the knee centre", shank: "the knee centre", foot: "the ankle centre"}
    for name, (link, p) in markers.items():
        length = limb.get(link)
        if length is not None:
            rng = PlausibleRange(f"a {link} marker's distance from the knee centre (the segment's length and "
                                 f"{mm_text(MARKER_REACH_MARGIN_M)} mm)", 0.0, length + MARKER_REACH_MARGIN_M,
                                 "the segment's girth")
        else:
            rng = RANGES["marker_reach_end"]
        d = float(np.linalg.norm(p))
        if rng.holds(d):
            continue
        what = f"marker '{name}' of {ms.source} on {link}: distance from {origin.get(link, 'its origin')}"
        if name in from_static:
            check_length(static.source, what, d, static.file_unit, rng)
        raise ImplausibleError(f"{ms.source}: marker '{name}': position_mm puts it {mm_text(d)} mm from "
                               f"{origin.get(link, 'the origin')} of {link}; {rng.text()}")


def check_cluster_scale(trial: MarkerTrial, markers: Mapping[str, tuple[str, FloatArray]], static: MarkerTrial,
                        links: Sequence[str]) -> None:
    """Refuse a trial whose markers on one segment are farther apart or closer than on the calibrated leg by more
    than :data:`~kneeopt.plausible.CLUSTER_RATIO` (a trial in another unit than its static trial); pairs closer
    than :data:`~kneeopt.plausible.CLUSTER_PAIR_MIN_M` on the leg do not count."""
    frames = _sampled(trial.n_frames)
    for link in links:
        names = [m for m, (ln, _) in markers.items() if ln == link and m in trial.labels]
        ratios = []
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                d_leg = float(np.linalg.norm(markers[a][1] - markers[b][1]))
                if d_leg < CLUSTER_PAIR_MIN_M:
                    continue
                d = np.linalg.norm(trial.positions[frames, trial.index(a)] - trial.positions[frames, trial.index(b)],
                                   axis=1)
                d = d[np.isfinite(d)]
                ratios.extend((d / d_leg).tolist())
        if ratios:
            check_ratio(trial.source, f"the {link} markers lie", float(np.median(ratios)), trial.file_unit,
                        against=f"on the leg calibrated on {static.source} (median over pairs and frames)")


def check_fit(trial: MarkerTrial, labels: Sequence[str], marker_mm: FloatArray, solved: FloatArray,
              translations_m: FloatArray | None) -> None:
    """Refuse a fit no leg gives: a marker RMS over all solved frames, or one marker's RMS, beyond
    :data:`~kneeopt.plausible.RANGES` ``marker_rms`` / ``marker_rms_one``; the knee's translations from the static
    pose (``translations_m`` (n, 3) [m]) beyond ``knee_displacement``.

    Parameters
    ----------
    marker_mm : (n, k) array
        Distances of the model markers from the measured ones [mm], NaN where missing.
    solved : (n,) bool array
    """
    d = np.asarray(marker_mm, dtype=float)[np.asarray(solved, dtype=bool)] * 1e-3
    if np.isfinite(d).any():
        rms = float(np.sqrt(np.nanmean(d * d)))
        _check_after_fit(trial, "the fit's marker RMS", rms, RANGES["marker_rms"])
        seen = np.isfinite(d).sum(axis=0)
        per = np.full(d.shape[1], np.nan)
        per[seen > 0] = np.sqrt(np.nansum(d * d, axis=0)[seen > 0] / seen[seen > 0])
        worst = int(np.nanargmax(per)) if np.isfinite(per).any() else -1
        if worst >= 0:
            _check_after_fit(trial, f"marker '{labels[worst]}''s RMS over the fit", float(per[worst]),
                             RANGES["marker_rms_one"])
    if translations_m is not None and len(translations_m):
        t = np.linalg.norm(np.asarray(translations_m, dtype=float), axis=1)
        _check_after_fit(trial, "the knee's largest translation from the static pose", float(t.max()),
                         RANGES["knee_displacement"])


def _check_after_fit(trial: MarkerTrial, what: str, value_m: float, rng: PlausibleRange) -> None:
    if not rng.holds(value_m):
        raise ImplausibleError(f"{trial.source}: {what} is {mm_text(value_m)} mm (markers in {trial.file_unit}, the "
                               f"unit it declares); {rng.text()}: a marker on the wrong segment, a trial in another "
                               "unit, or a knee the markers do not fit")


__all__ = ["check_cluster_scale", "check_fit", "check_knee_translation", "check_marker_reach", "check_not_all_short",
           "check_segment_sizes", "check_trial_span", "frame_range", "frame_span_m", "require_frames"]
