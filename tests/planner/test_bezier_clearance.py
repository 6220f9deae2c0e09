import numpy as np
import pytest

from planner import BezierCurve, MonomialCurve, bezier, clearance
from tests.conftest import de_casteljau, power_polynomials


@pytest.mark.parametrize("degree", [0, 1, 5, 11, 17])
@pytest.mark.parametrize("count", [1, 7, 31, 32, 2001])
def test_basis_is_the_bernstein_polynomials_cached_or_not(degree, count):
    """Column k is B_{k,n}, the curve of the k-th unit control point, by de Casteljau, on
    grids computed each time (below 32 points) and cached; B = 1 at the ends."""
    tau = np.random.default_rng(degree).uniform(0.0, 1.0, count)
    tau[0] = 0.0
    if count > 1:
        tau[-1] = 1.0
    basis = bezier.basis_matrix(degree, tau)
    unit = np.eye(degree + 1)
    expected = np.array([[de_casteljau(unit[k], t) for k in range(degree + 1)] for t in tau])
    assert basis.shape == (count, degree + 1)
    np.testing.assert_allclose(basis, expected, rtol=0.0, atol=1e-14)
    assert basis[0, 0] == 1.0 and (count == 1 or basis[-1, -1] == 1.0)


def test_split_pieces_trace_the_same_curve():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(8, 2))
    left, right = bezier.split_matrices(7, 0.3)
    s = np.linspace(0, 1, 11)
    whole = bezier.evaluate(points, np.concatenate([0.3 * s, 0.3 + 0.7 * s]))[0]
    pieces = np.concatenate(
        [bezier.evaluate(left @ points, s)[0], bezier.evaluate(right @ points, s)[0]]
    )
    np.testing.assert_allclose(pieces, whole, atol=1e-12)


@pytest.mark.parametrize("degree", [0, 1, 10])
def test_restricted_points_trace_the_curve_on_each_interval(degree):
    """S_k(u) = Z(lo_k + (hi_k - lo_k) u) by de Casteljau at each u; the whole interval
    gives the points back exactly."""
    rng = np.random.default_rng(degree)
    points = rng.normal(size=(degree + 1, 2))
    lo = np.array([0.0, 0.0, 0.2, 0.37, 0.5])
    hi = np.array([1.0, 0.3, 1.0, 0.81, 0.5 + 1e-7])
    local = bezier.restricted_points(points, lo, hi)
    assert local.shape == (lo.size, degree + 1, 2)
    np.testing.assert_array_equal(local[0], points)
    for k in range(lo.size):
        for u in np.linspace(0.0, 1.0, 9):
            expected = de_casteljau(points, lo[k] + (hi[k] - lo[k]) * u)
            np.testing.assert_allclose(de_casteljau(local[k], u), expected, atol=1e-14)


def test_derivatives_match_power_basis():
    rng = np.random.default_rng(1)
    curve = BezierCurve(rng.normal(size=(10, 2)), 3.0)
    x, y = power_polynomials(curve)
    t = np.linspace(0, 3, 17)
    flag = curve.flag(t, 3)
    for j in range(4):
        np.testing.assert_allclose(flag[0, j], x.deriv(j)(t), atol=1e-9)
        np.testing.assert_allclose(flag[1, j], y.deriv(j)(t), atol=1e-9)


def test_monomial_to_bezier_is_exact():
    curve = MonomialCurve(np.array([1.0, -2.0, 0.5, 0.3, -0.1]), np.array([0.0, 1.0, 2.0]), 2.5)
    as_bezier = BezierCurve(curve.bezier_points(), 2.5)
    t = np.linspace(0, 2.5, 23)
    np.testing.assert_allclose(as_bezier.flag(t, 3), curve.flag(t, 3), atol=1e-10)


def test_squared_distance_coefficients_are_the_polynomial():
    rng = np.random.default_rng(2)
    points = rng.normal(size=(6, 2))
    centre = np.array([0.3, -0.2])
    coeffs = bezier.squared_distance_coefficients(points, centre)
    tau = np.linspace(0, 1, 31)
    direct = np.sum((bezier.evaluate(points, tau)[0] - centre) ** 2, axis=1)
    via = bezier.basis_matrix(10, tau) @ coeffs
    np.testing.assert_allclose(via, direct, atol=1e-12)


@pytest.mark.parametrize("seed", range(20))
def test_certified_clearance_is_a_tight_lower_bound(seed):
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(10, 2)) * 3
    centres = rng.normal(size=(3, 2)) * 3
    radii = rng.uniform(0.2, 1.0, 3)
    tau = np.linspace(0, 1, 400_001)
    z = bezier.evaluate(points, tau)[0]
    dense = clearance.sampled_clearance(z[:, 0], z[:, 1], centres, radii)
    proven = clearance.certified_clearance(points, centres, radii)
    # A proof never exceeds the truth, and it is tight (dense grid error is ~ 1e-10 here).
    assert np.all(proven <= dense + 1e-9)
    np.testing.assert_allclose(proven, dense, atol=2e-6)


@pytest.mark.parametrize("seed", range(6))
def test_all_discs_at_once_match_one_disc_at_a_time(seed):
    """The batched branch and bound gives each disc the bound of its own single-disc run."""
    rng = np.random.default_rng(100 + seed)
    points = rng.normal(size=(12, 2)) * 3
    # Random discs, one centred on the curve (it passes through) and one tangent to it.
    on_curve = bezier.evaluate(points, np.array([0.37, 0.61]), 1)
    normal = np.array([-on_curve[1][1, 1], on_curve[1][1, 0]])
    normal /= np.linalg.norm(normal)
    centres = np.vstack([rng.normal(size=(5, 2)) * 3, on_curve[0][0], on_curve[0][1] + normal])
    radii = np.concatenate([rng.uniform(0.2, 1.0, 5), [0.5, 1.0]])
    one_by_one = np.array(
        [
            np.sqrt(max(clearance.certified_distance_squared(points, c, 1e-6, radius=r), 0.0)) - r
            for c, r in zip(centres, radii, strict=True)
        ]
    )
    batched = clearance.certified_clearance(points, centres, radii, 1e-6)
    np.testing.assert_allclose(batched, one_by_one, atol=1e-9)
    assert batched[5] == pytest.approx(-0.5, abs=1e-9)  # the curve crosses the centre
    tau = np.linspace(0.0, 1.0, 200_001)
    z = bezier.evaluate(points, tau)[0]
    dense = clearance.sampled_clearance(z[:, 0], z[:, 1], centres, radii)
    assert np.all(batched <= dense + 1e-9)  # a proof never exceeds the truth
    assert batched[6] <= 1e-9  # tangent (or closer, where the curve bends towards it)
    # With ``enough``, discs far beyond it may stay loose but never exceed their true bound.
    enough = float(batched.min()) + 0.01
    loose = clearance.certified_clearance(points, centres, radii, 1e-6, enough=enough)
    assert np.all(loose <= one_by_one + 1e-9)
    assert loose.min() == pytest.approx(batched.min(), abs=1e-9)
    assert clearance.certified_clearance(points, np.zeros((0, 2)), []).shape == (0,)


@pytest.mark.parametrize("offset", [3e-6, 1e-7, -3e-6])
@pytest.mark.parametrize("ends", [(-1.0, 1.7), (-0.3, 2.9), (-1.3, 0.4)])
def test_a_curve_that_grazes_a_disc_within_the_tolerance_gets_the_sign_right(ends, offset):
    """A straight piece that passes ``offset`` m from a disc, far less than the 1e-5 m
    tolerance, nearest at a tau that no halving reaches: the proof is refined until it says
    on which side of the boundary the piece passes (before, 1e-7 m came out as -2.4e-6 m)."""
    radius = 0.5
    a, b = np.array([ends[0], radius + offset]), np.array([ends[1], radius + offset])
    points = np.array([a, a, b, b])
    proven = clearance.certified_clearance(points, [[0.0, 0.0]], [radius], 1e-5)[0]
    assert proven <= offset + 1e-12  # never above the truth
    if offset > 0:
        assert proven >= 0.0
    else:
        assert proven == pytest.approx(offset, abs=1e-5)
    single = clearance.certified_distance_squared(points, np.zeros(2), 1e-5, radius=radius)
    assert (np.sqrt(single) - radius >= 0.0) == (offset > 0)
