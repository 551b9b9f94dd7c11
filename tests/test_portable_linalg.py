"""The CPU-independent solvers against NumPy's LAPACK (the independent reference); that
their bits do not depend on the BLAS is held by the pinned flight of test_front_door."""

from __future__ import annotations

import math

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


def test_lstsq_refuses_non_finite_input_and_negative_rcond() -> None:
    a = np.eye(2)
    with pytest.raises(ValueError, match="finite"):
        pl.lstsq(np.array([[1.0, np.nan], [0.0, 1.0]]), np.ones(2))
    with pytest.raises(ValueError, match="finite"):
        pl.lstsq(a, np.array([1.0, np.inf]))
    with pytest.raises(ValueError, match="rcond must be >= 0"):
        pl.lstsq(a, np.ones(2), rcond=-1.0)


def test_compiled_sums_are_cpythons_fsum_bit_for_bit() -> None:
    # Correctly rounded sums (math.fsum, the independent reference), also where the
    # products cancel to the last bit and span 40 decades.
    rng = np.random.default_rng(11)
    partials = np.empty(400)
    for trial in range(3000):
        n = int(rng.integers(1, 300))
        x = rng.normal(size=n) * 10.0 ** rng.integers(-20, 20, size=n)
        y = rng.normal(size=n) * 10.0 ** rng.integers(-20, 20, size=n)
        if trial % 3 == 0:
            y = -x * (1.0 + 1e-16 * rng.normal(size=n))
        rows = np.stack([x, y])
        assert pl._exact_dot(rows, 0, rows, 1, partials) == math.fsum(x * y)


def test_compiled_hypot_is_cpythons_bit_for_bit() -> None:
    # libm's hypot differs from CPython's in the last bit for about 1 argument in 200
    # near 1; the rotations of lstsq use CPython's algorithm, compiled.
    rng = np.random.default_rng(13)
    zs = np.concatenate([rng.normal(size=20000) * 10.0 ** rng.integers(-300, 300, 20000),
                         rng.normal(size=20000), [0.0, -0.0, 1.08e308, np.inf, -np.inf]])
    ys = np.concatenate([np.ones(40000), rng.normal(size=5)])
    for y, z in zip(ys, zs, strict=True):
        assert pl._hypot(y, z) == math.hypot(y, z)


def test_norms_match_numpy() -> None:
    rng = np.random.default_rng(7)
    v = rng.normal(size=7)
    assert pl.dot(v, v) == pytest.approx(float(v @ v), rel=1e-15)
    assert pl.norm(np.array([3.0, 4.0])) == 5.0


def test_the_child_compile_asks_for_the_signature_lstsq_runs() -> None:
    # Once lstsq has run, its kernel is in memory for the types compile_lstsq_in_child
    # names: nothing is started (a wrong signature would start a useless child).
    pl.lstsq(np.eye(3), np.ones(3))
    assert pl.compile_lstsq_in_child() is None
