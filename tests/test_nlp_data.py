"""A built NLP takes its data as CasADi parameters: one build serves many solves."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kneeopt.errors import DataError, UnknownNameError
from kneeopt.kinds.estimation import estimation_problem, load_estimation
from kneeopt.nlp.problem import build_nlp, solve_nlp

ROOT = Path(__file__).resolve().parents[1]
E20 = ROOT / "problems" / "ciszkiewicz2014_estimate20.toml"


@pytest.fixture(scope="module")
def problem():
    return estimation_problem(load_estimation(E20))


def test_data_are_declared_by_terms_and_samples(problem):
    built = build_nlp(problem)
    names = built.data_names
    assert {f"grood_suntay.reference_{k}" for k in ("beta", "gamma", "px", "py", "pz")} <= set(names)
    assert [n for n in names if n.endswith("driver_value")] == [f"s{k}.driver_value" for k in range(9)]
    ref = problem.terms[0].reference_values()
    np.testing.assert_array_equal(built.data("grood_suntay.reference_py"), ref["py"])
    assert built.p_values.size == sum(built.data(n).size for n in names)


def test_resolve_with_new_data_equals_a_fresh_build(problem):
    built = build_nlp(problem)
    first = solve_nlp(built)
    shifted = built.data("grood_suntay.reference_px") + 0.3  # mm
    built.set_data(**{"grood_suntay.reference_px": shifted})
    again = solve_nlp(built)
    fresh = build_nlp(problem).set_data(**{"grood_suntay.reference_px": shifted})
    check = solve_nlp(fresh)
    assert first.success and again.success and check.success
    for k in first.parameters:
        assert again.parameters[k] == pytest.approx(check.parameters[k], abs=1e-12)
    # the new data changed the answer: the fitted motion follows the shifted reference
    assert max(abs(again.parameters[k] - first.parameters[k]) for k in first.parameters) > 1e-5
    # the objective and errors of the built NLP are those of its current data
    assert built.objective(again.x) == pytest.approx(again.objective, abs=1e-15)
    assert built.objective(first.x) > 1e-6


def test_set_data_checks_names_and_shapes(problem):
    built = build_nlp(problem)
    with pytest.raises(UnknownNameError, match="grood_suntay.reference_py"):
        built.set_data(reference=np.zeros(9))
    with pytest.raises(DataError, match=r"'grood_suntay.reference_px' has shape \(9,\), got \(8,\)"):
        built.set_data(**{"grood_suntay.reference_px": np.zeros(8)})
