"""The CPU-independent solvers against NumPy's LAPACK (the independent reference); that
their bits do not depend on the BLAS is held by the pinned flight of test_front_door."""

from __future__ import annotations

import numpy as np
import pytest

from uasfault_env import portable_linalg as pl


def _matrices() -> list[np.ndarray]:
    rng = np.random.default_rng(3)
    out = []
    for m, n in [(1, 1), (4, 4), (5, 3), (200, 3), (7, 9), (3, 5), (16, 9)]:
        a = rng.normal(size=(m, n)) * rng.uniform(0.01, 100.0, size=n)  # unequal columns
        out.append(a)
        if n > 2:
            flat = a.copy()
            flat[:, 1] = 0.0  # a flat column (a table's edge in the trim)
            out.append(flat)
            twin = a.copy()
            twin[:, 2] = -3.0 * twin[:, 0]  # rank-deficient
            out.append(twin)
    return out


@pytest.mark.parametrize("a", _matrices(), ids=lambda a: "x".join(map(str, a.shape)))
def test_lstsq_is_numpys_minimum_norm_solution(a: np.ndarray) -> None:
    rng = np.random.default_rng(a.size)
    for b in (rng.normal(size=a.shape[0]), rng.normal(size=(a.shape[0], 2))):
        ref = np.linalg.lstsq(a, b, rcond=None)[0]
        got = pl.lstsq(a, b)
        assert got.shape == ref.shape
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-11 * max(1.0, np.abs(ref).max()))


def test_lstsq_cuts_small_singular_values_at_rcond() -> None:
    a = np.diag([1.0, 1e-4])
    b = np.array([1.0, 1.0])
    np.testing.assert_allclose(pl.lstsq(a, b), [1.0, 1e4], rtol=1e-12)
    np.testing.assert_allclose(pl.lstsq(a, b, rcond=1e-3), [1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(np.linalg.lstsq(a, b, rcond=1e-3)[0], [1.0, 0.0], atol=1e-15)


def test_lstsq_refuses_mismatched_shapes() -> None:
    with pytest.raises(ValueError, match=r"\(M, N\) matrix .* shapes \(3, 2\) and \(4,\)"):
        pl.lstsq(np.ones((3, 2)), np.ones(4))


def test_solve_spd_matches_lapack_and_refuses_an_indefinite_matrix() -> None:
    rng = np.random.default_rng(5)
    for n in (1, 4, 9):
        f = rng.normal(size=(n, n))
        a = f @ f.T + 1e-3 * np.eye(n)
        b = rng.normal(size=n)
        ref = np.linalg.solve(a, b)
        np.testing.assert_allclose(pl.solve_spd(a, b), ref, rtol=0,
                                   atol=1e-9 * np.abs(ref).max())
    with pytest.raises(ValueError, match="not positive definite"):
        pl.solve_spd(np.array([[1.0, 2.0], [2.0, 1.0]]), np.ones(2))


def test_products_and_norms_match_numpy() -> None:
    rng = np.random.default_rng(7)
    a, v = rng.normal(size=(7, 9)), rng.normal(size=7)
    np.testing.assert_allclose(pl.gram(a), a.T @ a, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(pl.transpose_times(a, v), a.T @ v, rtol=1e-13, atol=1e-13)
    assert pl.dot(v, v) == pytest.approx(float(v @ v), rel=1e-15)
    assert pl.norm(np.array([3.0, 4.0])) == 5.0
