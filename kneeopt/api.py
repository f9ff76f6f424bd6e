"""The top-level Python API: what the CLI does, for scripts and notebooks.

Each function parses, calls the layers below and writes results, as its command does;
no science lives here.
"""

from __future__ import annotations

from pathlib import Path


def solve(problem, out_dir=None, progress=None, overwrite=False, *, folder=None):
    """Solve a problem file of any registered kind: the one entry point (``kneeopt solve FILE --out DIR`` calls it).

    Parameters
    ----------
    problem : path or LoadedProblem
        A problem file (TOML), or one already read by :func:`kneeopt.kinds.registry.load_problem`.
    out_dir : path, optional
        Where the kind's result files and figures go (default ``out/<file stem>``), written as one
        transaction (:class:`~kneeopt.files.OutputFolder`, which checks the folder first and
        raises :class:`~kneeopt.errors.OutputError`); the kind writes only into its staging folder.
    progress : callable(done, total), optional
    overwrite : bool
        Write into a non-empty folder that kneeopt did not write.
    folder : OutputFolder, optional
        The transaction to write into instead of one made from ``out_dir`` (the CLI's, whose errors
        name ``--out``).

    Returns
    -------
    RunReport
        ``status``, ``files`` (final paths), ``lines`` and ``result``: the kind's typed result
        (e.g. :class:`~kneeopt.kinds.estimation.EstimationResult`). A failed solve leaves the
        folder's files as they were, writes ``failed/result.json`` and has ``report.success`` False.
    """
    from .files import FAILED, OutputFolder
    from .kinds.registry import LoadedProblem, load_problem
    from .viz.problem_figures import write_problem_figures

    lp = problem if isinstance(problem, LoadedProblem) else load_problem(problem)
    if folder is None:
        out = Path(out_dir) if out_dir is not None else Path("out") / lp.source.stem
        folder = OutputFolder(out, "solve", overwrite=overwrite, flag="out_dir", argv=[str(lp.source), str(out)])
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
