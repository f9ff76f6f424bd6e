"""Views: meshcat scenes (:class:`Viewer`) and matplotlib figures (:mod:`kneeopt.viz.figures`).

meshcat and matplotlib are imported inside the functions that draw, never at import time.
"""

from .viewer import Style, Viewer

__all__ = ["Style", "Viewer"]
