"""Problem kind 'estimation': a mechanism's parameters fitted to a reference motion (seed 000 Eq. 2.23).

:mod:`.kind` holds the file spec, the stages, the typed result and its writer;
:mod:`.sensitivity` the parameter sensitivity of an estimation problem (Eq. 2.21-2.22).
"""

from .kind import (
    EstimationKind,
    EstimationResult,
    EstimationSpec,
    estimation_problem,
    fitted_motion,
    initial_configurations,
    load_estimation,
    read_parameter_table,
    read_reference_table,
    solve_estimation,
    write_estimation,
)

__all__ = ["EstimationKind", "EstimationResult", "EstimationSpec", "estimation_problem", "fitted_motion",
           "initial_configurations", "load_estimation", "read_parameter_table", "read_reference_table",
           "solve_estimation", "write_estimation"]
