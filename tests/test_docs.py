"""The examples in docstrings are executable and true."""

import doctest

import solver


def test_solver_package_doctest():
    result = doctest.testmod(solver)
    assert result.attempted > 0 and result.failed == 0
