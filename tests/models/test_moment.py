"""The moment lookup (models/moment.py, docs/physics.md §2) against the table it comes from."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline

from models.errors import ProblemError, SolverError
from models.moment import moment_about_com, needs_time
from problems import Moment

AT = (0.0, 0.4, 0.9, 1.3, 2.0)
VALUE = (3.0, -2.0, 5.5, 0.0, 1.0)


def test_a_table_gives_its_values_at_its_knots():
    table = Moment("table", "s", AT, VALUE)
    np.testing.assert_allclose(moment_about_com(table, np.array(AT)), VALUE, rtol=0, atol=1e-12)


def test_a_table_over_t_is_looked_up_at_the_times():
    table = Moment("table", "t", AT, VALUE)
    s = np.full(len(AT), 7.0)  # off the table: only t counts
    np.testing.assert_allclose(moment_about_com(table, s, np.array(AT)), VALUE, rtol=0, atol=1e-12)
    assert needs_time(table) and not needs_time(Moment("table", "s", AT, VALUE))
    with pytest.raises(SolverError, match="table over t: its lookup needs times"):
        moment_about_com(table, s)


def test_a_constant_and_no_moment():
    s = np.linspace(0.0, 1.0, 4)
    np.testing.assert_array_equal(moment_about_com(Moment("constant", "s", None, 12.5), s), np.full(4, 12.5))
    np.testing.assert_array_equal(moment_about_com(None, s), np.zeros(4))
    assert not needs_time(Moment("constant", "t", None, 1.0)) and not needs_time(None)
    x = ca.SX.sym("x")
    assert moment_about_com(None, x) == 0.0 and moment_about_com(Moment("constant", "s", None, 2.0), x) == 2.0


def test_outside_the_table_it_refuses_or_holds_the_end_values():
    table = Moment("table", "s", AT, VALUE)
    with pytest.raises(ProblemError, match=r"^moment.at is defined from 0 to 2, asked at 2.5$"):
        moment_about_com(table, np.array([1.0, 2.5]))
    np.testing.assert_allclose(moment_about_com(table, np.array([-0.3, 2.5]), clip=True), [3.0, 1.0], atol=1e-12)


@given(st.lists(st.floats(0.0, 2.0), min_size=1, max_size=20))
def test_the_casadi_expression_is_the_spline(points):
    # the NLP's symbolic moment is the same piecewise cubic as the numbers (scipy's not-a-knot spline)
    table = Moment("table", "s", AT, VALUE)
    x = ca.SX.sym("x")
    f = ca.Function("m", [x], [moment_about_com(table, x)])
    xs = np.array(points)
    got = np.array([float(f(v)) for v in xs])
    np.testing.assert_allclose(got, CubicSpline(AT, VALUE)(xs), rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(got, moment_about_com(table, xs), rtol=1e-13, atol=1e-12)
