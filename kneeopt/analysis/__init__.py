"""Analyses of measured motions: the motion tasks of seed 001 chapter 5."""

from .motion_tasks import (
    MT1Result,
    MT2Result,
    MT3Result,
    analyze,
    analyze_mt1,
    analyze_mt2,
    analyze_mt3,
)

__all__ = ["MT1Result", "MT2Result", "MT3Result", "analyze", "analyze_mt1", "analyze_mt2", "analyze_mt3"]
