"""The top-level Python API: what the CLI does, for scripts and notebooks.

Each function parses, calls the layers below and writes results, as its command does;
no science lives here.
"""

from __future__ import annotations

from pathlib import Path


def solve(problem_file, out_dir=None, progress=None, overwrite=False):
    """Solve a problem file of any registered kind, as ``kneeopt solve FILE --out DIR``.

    Writes the kind's result files and figures into ``out_dir`` (default ``out/<file stem>``)
    as one transaction (:class:`~kneeopt.io.files.OutputFolder`, which checks the folder first
    and raises :class:`~kneeopt.errors.OutputError`), and returns the
    :class:`~kneeopt.kinds.registry.RunReport` (``status``, ``files``, ``result``). A failed solve
    leaves ``out_dir``'s files as they were, writes ``out_dir/failed/result.json`` and has
    ``report.success`` False.
    """
    from .io.files import FAILED, OutputFolder
    from .kinds.registry import load_problem
    from .viz.problem_figures import write_problem_figures

    lp = load_problem(problem_file)
    out = Path(out_dir) if out_dir is not None else Path("out") / Path(problem_file).stem
    folder = OutputFolder(out, "solve", overwrite=overwrite, flag="out_dir", argv=[str(problem_file), str(out)])
    with folder as stage:
        report = lp.kind.run(lp.spec, stage, progress)
        if report.success:
            report.files.extend(write_problem_figures(lp.kind.name, report.result, stage))
        else:
            folder.fail(f"the solve failed: {report.status}")
    report.files = [folder.final(f) for f in report.files] if report.success else [folder.path / FAILED / "result.json"]
    return report


def load(urdf_file):
    """Load a mechanism (URDF with kneeopt closures): :func:`kneeopt.model.load_mechanism`."""
    from .model import load_mechanism

    return load_mechanism(urdf_file)
