"""Where the project's own files are: the ``data/`` folder of tables typed from the seeds.

In a checkout (and an editable install) it sits next to the package; with a plain install,
run from the checkout, it is ``./data``; ``$KNEEOPT_DATA`` names it explicitly.
"""

from __future__ import annotations

import os
from pathlib import Path

from .errors import DataError


def project_data_file(name: str) -> Path:
    """Path of ``data/<name>``, searched in ``$KNEEOPT_DATA``, next to the package, then ``./data``."""
    candidates = []
    if os.environ.get("KNEEOPT_DATA"):
        candidates.append(Path(os.environ["KNEEOPT_DATA"]))
    candidates.append(Path(__file__).resolve().parents[1] / "data")
    candidates.append(Path.cwd() / "data")
    for folder in candidates:
        if (folder / name).is_file():
            return folder / name
    tried = ", ".join(str(c) for c in candidates)
    raise DataError(f"project data file '{name}' not found (looked in {tried}); run from the kneeopt checkout "
                    f"or set KNEEOPT_DATA to its data/ folder")
