"""lielib.confidence: dual-quaternion mean, kinematic covariances and ellipsoids, RTCL, and the
reproduction of Tables 2-5 of Yu et al. (2023) from their Table 1."""

import dataclasses

import numpy as np
import pytest
from scipy import stats

from lielib import confidence as C
from lielib import dualquat, euler, quaternion, se3, so3, uncertainty


def same_pose(a, b, tol=1e-10):
    """Dual quaternions a and b are the same displacement (a = +-b)."""
    a, b = np.asarray(a), np.asarray(b)
    sign = np.where(np.sum(a[..., :4] * b[..., :4], axis=-1, keepdims=True) < 0, -1.0, 1.0)
    np.testing.assert_allclose(a, sign * b, atol=tol, rtol=0)


def cloud(rng, n, spread, center=None):
    """n poses Exp-scattered around ``center`` with body-frame spread ``spread``."""
    center = se3.random(rng) if center is None else center
    xi = rng.standard_normal((n, 6)) * spread
    return center, center @ se3.exp(xi)


@pytest.fixture
def table1():
    return C.load_yu2023_table1()


@pytest.fixture
def table1_dq(table1):
    return C.yu2023_dual_quaternions(*table1)


# -- mean ----------------------------------------------------------------------------------------
def test_mean_of_identical_displacements_is_that_displacement(rng):
    q = dualquat.from_matrix(se3.random(rng, translation_scale=5.0))
    copies = np.stack([q, -q, q, q, -q])  # -q is the same displacement
    same_pose(C.dual_quaternion_mean(copies), q, 1e-12)


def test_mean_is_left_and_right_equivariant(rng):
    _, T = cloud(rng, 9, 0.3)
    A, B = dualquat.from_matrix(se3.random(rng, size=2, translation_scale=3.0))
    dq = dualquat.from_matrix(T)
    moved = dualquat.multiply(dualquat.multiply(A, dq), B)
    expect = dualquat.multiply(dualquat.multiply(A, C.dual_quaternion_mean(dq)), B)
    same_pose(C.dual_quaternion_mean(moved), expect, 1e-12)


def test_mean_is_unit_and_batched(rng):
    dq = dualquat.from_matrix(cloud(rng, 6, 0.5)[1])
    batch = np.stack([dq, dq[::-1]])
    v = C.dual_quaternion_mean(batch)
    assert v.shape == (2, 8)
    n = dualquat.norm(v)
    np.testing.assert_allclose(n.re, 1.0, atol=1e-14)
    np.testing.assert_allclose(n.du, 0.0, atol=1e-14)
    same_pose(v[0], v[1], 1e-12)  # the mean does not depend on the order


def test_mean_does_not_depend_on_the_order_or_the_signs_at_a_wide_spread(rng):
    # 50 deg of spread: some displacements lie more than a half turn (of the quaternion sphere's
    # 90 deg) from others, so a rule that aligns to one of them depends on which comes first.
    dq = dualquat.from_matrix(cloud(rng, 40, np.radians(50.0))[1])
    v = C.dual_quaternion_mean(dq)
    for _ in range(5):
        same_pose(C.dual_quaternion_mean(dq[rng.permutation(40)]), v, 1e-12)
    # the farthest displacement first, as the confidence chapter tried it
    far = np.argsort(np.abs(np.sum(dq[:, :4] * v[:4], axis=-1)))
    same_pose(C.dual_quaternion_mean(dq[far]), v, 1e-12)
    # every second sign flipped: each Q_i is the same displacement as -Q_i
    flips = np.where(np.arange(40) % 2 == 0, -1.0, 1.0)[:, None]
    same_pose(C.dual_quaternion_mean(flips * dq), v, 1e-12)


def test_alignment_makes_distinct_nearby_displacements_with_one_sign_flipped_agree(rng):
    center, T = cloud(rng, 7, 0.05)
    dq = dualquat.from_matrix(T)
    dq = dq * np.sign(np.sum(dq[:, :4] * dq[:1, :4], axis=-1, keepdims=True))
    flipped = dq.copy()
    flipped[3] *= -1.0
    v = C.dual_quaternion_mean(dq)
    same_pose(C.dual_quaternion_mean(flipped), v, 1e-12)
    # without the alignment the flipped copy would cancel one displacement and add another's
    # negative: the mean would move by about two of the seven, far above 1e-12
    naive = dualquat.normalize(np.sum(flipped, axis=0))
    assert np.linalg.norm(se3.minus(dualquat.to_matrix(v), dualquat.to_matrix(naive))) > 1e-3


def test_mean_of_coaxial_screws_is_a_screw_about_that_axis(rng):
    # Yu et al. eqs. (9)-(10): displacements about one screw axis average to one about it.
    l = quaternion.normalize(np.r_[0.0, rng.standard_normal(3)])[1:]
    m = np.cross(rng.standard_normal(3), l)
    theta = rng.uniform(0.1, 1.2, 6)
    d = rng.uniform(-2.0, 2.0, 6)
    v = C.dual_quaternion_mean(dualquat.from_screw(l, m, theta, d))
    lv, mv, thv, dv = dualquat.to_screw(v)
    np.testing.assert_allclose(lv, l, atol=1e-12)
    np.testing.assert_allclose(mv, m, atol=1e-12)
    # and eq. (10): tan(theta_V/2) is the ratio of the sums of sines and cosines of theta_i/2
    np.testing.assert_allclose(np.tan(thv / 2), np.sum(np.sin(theta / 2)) / np.sum(np.cos(theta / 2)))


def test_dq_mean_and_se3_mean_agree_to_second_order(rng):
    center = se3.random(rng)
    xi = rng.standard_normal((20, 6)) * np.r_[1.0, 2.0, 0.5, 1.0, 0.3, 2.0]
    gaps = []
    for s in (1e-2, 1e-3):
        T = center @ se3.exp(s * xi)
        Ms = uncertainty.mean(T)
        Md = dualquat.to_matrix(C.dual_quaternion_mean(dualquat.from_matrix(T)))
        gaps.append(np.linalg.norm(se3.minus(Ms, Md)))
        assert gaps[-1] < s  # the same mean to first order at least
    order = np.log10(gaps[0] / gaps[1])  # the gap shrinks like spread**order
    assert 2.8 < order < 3.2


# -- relative displacements, dual Rodrigues parameters, covariances ------------------------------
def paper_eq13(v):
    """The paper's 4x4 matrix [V*] of eq. (13), for V scalar last (V1, V2, V3, V4)."""
    v1, v2, v3, v4 = v
    return np.array([[v4, v3, -v2, -v1], [-v3, v4, v1, -v2], [v2, -v1, v4, -v3], [v1, v2, v3, v4]])


def test_right_relative_displacement_is_the_paper_eq13(rng, table1_dq):
    v = C.dual_quaternion_mean(table1_dq)
    w = C.relative_displacements(table1_dq, v, side="right")
    vr, vd = quaternion.to_scalar_last(v[:4]), quaternion.to_scalar_last(v[4:])
    qr, qd = quaternion.to_scalar_last(table1_dq[:, :4]), quaternion.to_scalar_last(table1_dq[:, 4:])
    # the dual matrix [V*] = [V*]_re + eps [V*]_du times the dual vector Q
    wr = qr @ paper_eq13(vr).T
    wd = qd @ paper_eq13(vr).T + qr @ paper_eq13(vd).T
    np.testing.assert_allclose(quaternion.to_scalar_last(w[:, :4]), wr, atol=1e-15)
    np.testing.assert_allclose(quaternion.to_scalar_last(w[:, 4:]), wd, atol=1e-13)


@pytest.mark.parametrize("side", ["right", "left"])
def test_relative_displacements_recompose(rng, side):
    dq = dualquat.from_matrix(cloud(rng, 5, 0.4)[1])
    v = C.dual_quaternion_mean(dq)
    w = C.relative_displacements(dq, v, side)
    back = dualquat.multiply(v, w) if side == "right" else dualquat.multiply(w, v)
    np.testing.assert_allclose(back, dq, atol=1e-13)


def test_kinematic_covariances_are_the_second_moments(rng):
    r, r0 = rng.standard_normal((2, 9, 3))
    S, S0 = C.kinematic_covariances(r, r0)
    np.testing.assert_allclose(S, sum(np.outer(x, x) for x in r) / 9, atol=1e-14)
    np.testing.assert_allclose(S0, sum(np.outer(x, x) for x in r0) / 9, atol=1e-14)
    for M in (S, S0):
        # einsum adds the same products in the same order for (i, j) and (j, i); a few ulps
        # of the largest entry allow for a summation path that does not
        np.testing.assert_allclose(M, M.T, rtol=0, atol=4 * np.finfo(float).eps * np.abs(M).max())
        assert np.linalg.eigvalsh(M).min() > 0


def test_principal_axes_ascending_orthonormal(rng):
    A = rng.standard_normal((4, 4))
    S = A @ A.T
    lam, E = C.principal_axes(S)
    assert np.all(np.diff(lam) > 0)
    np.testing.assert_allclose(E.T @ E, np.eye(4), atol=1e-13)
    np.testing.assert_allclose(E @ np.diag(lam) @ E.T, S, atol=1e-12)
    assert np.all(np.max(E, axis=0) >= np.max(-E, axis=0))  # sign fixed: largest entry positive


# -- ellipsoids ----------------------------------------------------------------------------------
def test_confidence_scale_is_the_chi_square_quantile():
    assert round(C.confidence_scale(0.95, 3) ** 2, 3) == 7.815  # the paper's alpha^2
    for level, dof in [(0.5, 1), (0.9, 2), (0.99, 6)]:
        a = C.confidence_scale(level, dof)
        assert stats.chi2.cdf(a * a, dof) == pytest.approx(level, abs=1e-12)


def test_ellipsoid_radii_surface_and_coverage(rng):
    A = rng.standard_normal((3, 3))
    S = A @ A.T + 0.1 * np.eye(3)
    alpha = C.confidence_scale(0.95, 3)
    lam, E = C.principal_axes(S)
    radii = C.ellipsoid_radii(lam, alpha)
    np.testing.assert_allclose(radii, alpha * np.sqrt(lam))
    pts = C.ellipsoid_surface(S, alpha, n=12)
    assert pts.shape == (12, 24, 3)
    np.testing.assert_allclose(C.mahalanobis2(pts, S), alpha**2, rtol=1e-12)
    # the extreme extents along each principal axis are the radii
    np.testing.assert_allclose(np.max(np.abs(pts @ E), axis=(0, 1)), radii, rtol=2e-2)
    x = rng.multivariate_normal(np.zeros(3), S, size=40000)
    assert np.mean(C.mahalanobis2(x, S) <= alpha**2) == pytest.approx(0.95, abs=0.005)
    assert C.ellipsoid_volume(lam, alpha) == pytest.approx(4 / 3 * np.pi * np.prod(radii))


@pytest.mark.parametrize("side", ["right", "left"])
def test_reversing_eq14_recovers_the_displacements(table1_dq, side):
    kc = C.kinematic_confidence(table1_dq, side=side)
    same_pose(kc.displacements(kc.r, kc.r0), table1_dq, 1e-12)
    # points on the ellipsoids map to displacements whose parameters are those points
    sr, sr0 = kc.surfaces(n=6)
    dq = kc.displacements(sr, sr0)
    r, r0 = kc.dual_rodrigues(dq)
    np.testing.assert_allclose(r, sr, atol=1e-15)
    np.testing.assert_allclose(r0, sr0, atol=1e-12)
    np.testing.assert_allclose(C.mahalanobis2(r0, kc.cov_r0), kc.alpha**2, rtol=1e-9)


def test_kinematic_confidence_on_table1(table1_dq):
    kc = C.kinematic_confidence(table1_dq)
    np.testing.assert_allclose(kc.radii_r, kc.alpha * np.sqrt(kc.eigenvalues_r))
    np.testing.assert_allclose(kc.radii_r0, kc.alpha * np.sqrt(kc.eigenvalues_r0))
    in_r, in_r0 = kc.contains(table1_dq)
    assert in_r.all() and in_r0.all()
    # the rotation ellipsoid is the same on either side (conjugation by V rotates it)
    left = C.kinematic_confidence(table1_dq, side="left")
    np.testing.assert_allclose(left.eigenvalues_r, kc.eigenvalues_r, rtol=1e-10)


def test_kinematic_confidence_of_pure_translations_is_flat(rng):
    t = rng.standard_normal((6, 3))
    dq = dualquat.from_rt(np.eye(3), t)
    kc = C.kinematic_confidence(dq)  # documented: builds, with zero rotational radii
    # no rotation at all: the rotational radii vanish to the rounding of the translations
    # (the square root of a rounding-sized eigenvalue, sqrt(eps) of the scale)
    assert np.all(kc.radii_r <= np.sqrt(np.finfo(float).eps) * kc.radii_r0.max())
    assert np.all(kc.radii_r0 > 0)
    with pytest.raises(ValueError, match="degenerate"):
        kc.contains(dq)


# -- RTCL ----------------------------------------------------------------------------------------
def test_rtcl_on_table1(table1):
    d, angles = table1
    x = C.rtcl_parameters(d, angles)
    region = C.rtcl(x)
    np.testing.assert_allclose(region.mean, np.r_[d.mean(0), angles.mean(0)])
    np.testing.assert_allclose(region.cov, np.cov(x.T, bias=True), atol=1e-13)
    assert region.alpha**2 == pytest.approx(stats.chi2.ppf(0.95, 6))
    m2 = region.mahalanobis2(x)
    assert m2.sum() == pytest.approx(7 * 6)  # sum_i x_i^T S^-1 x_i = n tr(I_k)
    assert np.all(m2 <= 6 + 1e-9)            # no point of 7 is further than n - 1
    assert region.contains(x).all()
    assert region.volume() > 0


# -- bad input -----------------------------------------------------------------------------------
def test_bad_input(rng, table1_dq):
    dq = table1_dq
    with pytest.raises(ValueError, match="at least 1"):
        C.dual_quaternion_mean(np.zeros((0, 8)))
    with pytest.raises(ValueError, match="unit dual quaternions"):
        C.dual_quaternion_mean(2.0 * dq)
    broken = dq.copy()
    broken[2, 4] += 0.5  # violates the Study condition qr . qd = 0
    with pytest.raises(ValueError, match="unit dual quaternions"):
        C.dual_quaternion_mean(broken)
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 8\)"):
        C.dual_quaternion_mean(dq[:, :7])
    with pytest.raises(ValueError, match="at least 4"):
        C.kinematic_confidence(dq[:3])
    with pytest.raises(ValueError, match="at least 2"):
        C.kinematic_covariances(np.zeros((1, 3)), np.zeros((1, 3)))
    with pytest.raises(ValueError, match="side"):
        C.relative_displacements(dq, dq[0], side="middle")
    with pytest.raises(ValueError, match="level"):
        C.confidence_scale(1.5, 3)
    with pytest.raises(ValueError, match="dof"):
        C.confidence_scale(0.95, 0)
    with pytest.raises(ValueError, match="symmetric"):
        C.principal_axes(np.array([[1.0, 2.0], [0.0, 1.0]]))
    with pytest.raises(ValueError, match="positive semi-definite"):
        C.principal_axes(np.diag([1.0, -1.0, 2.0]))
    with pytest.raises(ValueError, match="degenerate"):
        C.mahalanobis2(np.ones(3), np.diag([1.0, 1.0, 0.0]))
    x = C.rtcl_parameters(*C.load_yu2023_table1())
    with pytest.raises(ValueError, match="at least 7"):
        C.rtcl(x[:6])
    flat = x.copy()
    flat[:, 3] = 0.0  # one parameter never varies
    with pytest.raises(ValueError, match="degenerate"):
        C.rtcl(flat)
    with pytest.raises(ValueError, match="euler_seq"):
        C.reproduce_tables(dataclasses.replace(C.YU2023_CONVENTIONS, euler_seq="abc"))


# -- the paper's data and tables -----------------------------------------------------------------
def test_table1_and_its_reading(table1):
    d, angles = table1
    assert d.shape == angles.shape == (7, 3)
    # the reading found for Table 2, written out from elementary rotations
    a, b, g = np.deg2rad(angles).T
    R = euler.elementary_matrix(2, g) @ euler.elementary_matrix(0, a) @ euler.elementary_matrix(1, b)
    np.testing.assert_allclose(C.yu2023_poses(d, angles)[:, :3, :3], R, atol=1e-15)
    np.testing.assert_allclose(C.yu2023_poses(d, angles)[:, :3, 3], d / 1000, atol=1e-15)
    same_pose(C.yu2023_dual_quaternions(d, angles), dualquat.from_rt(R, d), 1e-15)


def test_printed_tables_are_consistent_transcriptions():
    t = C.load_yu2023_tables()
    shapes = {"table2": (8, 8), "table3": (7, 8), "table4": (7, 6), "table5_sigma_r": (3, 3),
              "table5_sigma_r0": (3, 3), "table5_lambda_r": (1, 3), "table5_lambda_r0": (1, 3)}
    assert {k: v.printed.shape for k, v in t.items()} == shapes
    for key in ("table2", "table3"):  # unit dual quaternions, to the printed precision
        q = t[key].value
        np.testing.assert_allclose(np.linalg.norm(q[:, :4], axis=1), 1.0, atol=2e-5)
        assert np.max(np.abs(np.sum(q[:, :4] * q[:, 4:], axis=1))) < 2e-4
    for s, lam in (("table5_sigma_r", "table5_lambda_r"), ("table5_sigma_r0", "table5_lambda_r0")):
        S = t[s].printed
        np.testing.assert_array_equal(S, S.T)  # printed numbers, not computed: exactly symmetric
        # trace = sum of eigenvalues, to the rounding of six printed numbers
        assert abs(np.trace(S) - t[lam].printed.sum()) <= 6 * 0.005


TABLES = ("table2", "table3", "table4", "table5_sigma_r", "table5_sigma_r0",
          "table5_lambda_r", "table5_lambda_r0")


@pytest.fixture(scope="module")
def reproduced():
    return C.reproduce_tables(C.YU2023_CONVENTIONS), C.reproduce_tables(C.PAPER_CONVENTIONS)


@pytest.mark.parametrize("name", TABLES)
def test_every_printed_entry_is_reproduced_to_its_rounding(reproduced, name):
    cmp = reproduced[0][name]
    assert cmp.within_rounding().all(), (name, cmp.deviation)
    assert cmp.ratio <= 1.0


def test_the_paper_equations_do_not_give_the_printed_numbers(reproduced):
    paper = reproduced[1]
    # rows Q_1..Q_7 of Table 2 do not depend on the mean, the V row does (its dual part, 7x)
    ok = paper["table2"].within_rounding()
    assert ok[:7].all() and ok[7, :4].all() and not ok[7, 4:7].any()
    np.testing.assert_allclose(paper["table2"].printed[7, 4:7] * 7, paper["table2"].computed[7, 4:7],
                               rtol=5e-3)
    for name in ("table3", "table4", "table5_sigma_r", "table5_sigma_r0", "table5_lambda_r0"):
        assert paper[name].ratio > 100, name
    # the rotational eigenvalues are the same on either side and with either mean
    assert paper["table5_lambda_r"].ratio <= 1.0


def test_table2_fixes_the_euler_reading_uniquely():
    grid = {k: C.CONVENTION_OPTIONS[k] for k in ("euler_seq", "euler_order", "passive", "dual_part")}
    ranked = C.search_conventions("table2", grid)
    good = [c for ratio, _, c in ranked if ratio <= 1.0]
    assert {(c.euler_seq, c.euler_order, c.passive, c.dual_part) for c in good} == {
        ("yxz", (1, 0, 2), False, "tq"), ("ZXY", (2, 0, 1), False, "tq")}  # one rotation, two spellings
    assert ranked[len(good)][0] > 10  # the next best reading is far outside the rounding


def test_table3_needs_q_vstar_and_the_printed_mean():
    grid = {"relative": C.CONVENTION_OPTIONS["relative"], "mean": C.CONVENTION_OPTIONS["mean"],
            "dual_part": ("tq", "qt"), "passive": (False, True)}
    ranked = C.search_conventions("table3", grid)
    good = [c for ratio, _, c in ranked if ratio <= 1.0]
    assert [(c.relative, c.mean, c.dual_part, c.passive) for c in good] == [
        ("QV*", "eq8_dual_over_n", "tq", False)]
    eq11 = [ratio for ratio, _, c in ranked if c.relative == "V*Q"]
    assert min(eq11) > 100


def test_table5_sigma0_is_in_square_metres():
    ranked = C.search_conventions("table5_sigma_r0", {"sigma0_unit": ("m^2", "mm^2"),
                                                      "covariance": ("eq15", "sample")})
    assert ranked[0][2].sigma0_unit == "m^2" and ranked[0][2].covariance == "eq15"
    assert ranked[0][0] <= 1.0 < ranked[1][0]


def propagated_rounding(name, previous):
    """Worst-case first-order effect on table ``name`` of rounding every printed entry of the
    table it is computed from (``source="printed"``): sum_j |d out / d in_j| * half_unit_j."""
    tables = C.load_yu2023_tables()
    base = C.reproduce_tables(C.YU2023_CONVENTIONS, "printed", tables)[name].computed
    prev = tables[previous]
    half = 0.5 * 10.0 ** (-prev.decimals.astype(float))
    total = np.zeros_like(base)
    for idx in np.ndindex(prev.printed.shape):
        printed = prev.printed.copy()
        printed[idx] += half[idx]
        moved = dict(tables, **{previous: dataclasses.replace(prev, printed=printed)})
        total += np.abs(C.reproduce_tables(C.YU2023_CONVENTIONS, "printed", moved)[name].computed - base)
    return total


@pytest.mark.parametrize("name,previous", [
    ("table3", "table2"), ("table4", "table3"), ("table5_sigma_r", "table4"),
    ("table5_sigma_r0", "table4"), ("table5_lambda_r", "table5_sigma_r"),
    ("table5_lambda_r0", "table5_sigma_r0")])
def test_each_table_follows_from_the_printed_previous_one(name, previous):
    # Each entry is its own rounding plus the propagated rounding of the printed inputs away.
    cmp = C.reproduce_tables(C.YU2023_CONVENTIONS, source="printed")[name]
    bound = cmp.half_unit + propagated_rounding(name, previous)
    assert np.all(np.abs(cmp.deviation) <= bound), (name, cmp.deviation, bound)
    chained = C.reproduce_tables(C.YU2023_CONVENTIONS, source="table1")[name]
    assert not np.array_equal(cmp.computed, chained.computed)  # it did start from the print


# -- Table-1 parameters of displacements, and the regions side by side -------------------------------
@pytest.mark.parametrize("changes", [{}, {"passive": True}, {"dual_part": "qt"},
                                     {"euler_seq": "XYZ", "euler_order": (0, 1, 2)},
                                     {"angle_unit": "rad"}])
def test_yu2023_parameters_invert_the_reading(rng, changes):
    conv = dataclasses.replace(C.YU2023_CONVENTIONS, **changes)
    d = rng.uniform(-20.0, 20.0, (5, 3))
    angles = rng.uniform(-80.0, 80.0, (5, 3)) * (np.pi / 180 if conv.angle_unit == "rad" else 1)
    d_back, angles_back = C.yu2023_parameters(C.yu2023_dual_quaternions(d, angles, conv), conv)
    np.testing.assert_allclose(d_back, d, atol=1e-12)
    np.testing.assert_allclose(angles_back, angles, atol=1e-11)


def test_yu2023_parameters_of_table1(table1, table1_dq):
    d, angles = C.yu2023_parameters(table1_dq)
    np.testing.assert_allclose(d, table1[0], atol=1e-12)
    np.testing.assert_allclose(angles, table1[1], atol=1e-12)
    with pytest.raises(ValueError, match="unit dual quaternions"):
        C.yu2023_parameters(2.0 * table1_dq)


def test_region_coverage_is_the_level_for_small_gaussian_spreads():
    # Block-diagonal, small: every region is exact to first order, and (r, r0) are then
    # independent, so both kinematic ellipsoids hold level^2.
    rng = np.random.default_rng(7)
    center = se3.from_rt(so3.exp([0.1, -0.2, 0.3]), [2.0, -1.0, 3.0])
    S = np.diag([0.5, 0.8, 0.3, 0.004, 0.006, 0.003]) ** 2
    n_fit, n_test = 4000, 6000
    fit, test = (dualquat.from_matrix(uncertainty.sample(center, S, n, rng))
                 for n in (n_fit, n_test))
    cov = C.region_coverage(fit, test)
    assert tuple(cov) == C.REGIONS
    # The band a right region fitted to n_fit draws keeps its share of n_test in (binomial
    # test draws plus the fit's own spread), alpha 1e-6 over the six comparisons.
    alpha = 1e-6 / 6
    for name, dof, ddof in (("kinematic_r", 3, 0), ("kinematic_r0", 3, 0),
                            ("dual_rodrigues_6d", 6, 0), ("rtcl", 6, 0), ("se3", 6, 1)):
        lo, hi = C.coverage_band(0.95, dof, n_fit, n_test, ddof, alpha)
        assert lo <= cov[name] <= hi, (name, cov[name], lo, hi)
    # both ellipsoids, independent: p^2, its fit spread at most twice p times one ellipsoid's
    p = C.predictive_coverage(0.95, 3, n_fit, ddof=0)
    sd = np.hypot(np.sqrt(p**2 * (1 - p**2) / n_test),
                  2 * p * C.fitted_coverage_sd(0.95, 3, n_fit, ddof=0))
    assert abs(cov["kinematic"] - p**2) <= stats.norm.isf(alpha / 2) * sd


def _one_direction_scaled(level, dof, c):
    """Exact coverage of the level region whose standard deviation along one axis is c times the truth."""
    from scipy import integrate
    a2 = stats.chi2.ppf(level, dof)
    inner = lambda t: stats.chi2.cdf(a2 - t / c ** 2, dof - 1) * stats.chi2.pdf(t, 1)
    return integrate.quad(inner, 0, a2 * c ** 2, limit=200)[0]


def test_coverage_band_holds_a_right_fitted_region_and_rejects_wrong_ones():
    # As in the confidence chapter's study: a tangent Gaussian on SE(3) fitted to 2000 draws,
    # its 95 % region tested on 20 000 new ones, far from the identity so the sides differ.
    rng = np.random.default_rng(11)
    center = se3.from_rt(so3.exp([0.0, 0.0, np.pi / 2]), [3.0, -1.0, 2.0])
    S = np.diag([0.5, 0.1, 0.1, 0.05, 0.02, 0.02]) ** 2
    n_fit, n_test = 2000, 20000
    fit = uncertainty.sample(center, S, n_fit, rng)
    test = uncertainty.sample(center, S, n_test, rng)
    M = uncertainty.mean(fit)
    S_fit = uncertainty.covariance(fit, M, ddof=1)
    a2 = stats.chi2.ppf(0.95, 6)
    lo, hi = C.coverage_band(0.95, 6, n_fit, n_test, ddof=1, alpha=1e-6 / 3)

    def share(cov, side="right"):
        return float(np.mean(uncertainty.mahalanobis(test, M, cov, side) ** 2 <= a2))

    assert lo <= share(S_fit) <= hi
    # A standard deviation 30 % too small along the fitted covariance's thinnest axis: the
    # exact coverage of that region is 10 spreads below the band, so it fails for any seed
    # but with probability ~1e-23.
    w, V = np.linalg.eigh(S_fit)
    thin = (V * np.r_[0.7 ** 2, np.ones(5)] * w) @ V.T
    sd = C.coverage_spread(0.95, 6, n_fit, n_test)
    assert (lo - _one_direction_scaled(0.95, 6, 0.7)) / sd > 10
    assert share(thin) < lo
    # The right covariance read on the other side: Ad(M) turns the wide x translation into y.
    assert share(S_fit, side="left") < lo
    # What a coverage test cannot see: a direction twice too WIDE adds little to a region that
    # already holds 95 % (exact coverage 0.969, about one spread above the band).
    assert _one_direction_scaled(0.95, 6, 2.0) < hi + 2 * sd


def test_coverage_spread_is_what_a_monte_carlo_of_fits_shows():
    # 1000 replicates of a fit to 1000 draws in 3-d and a test on 10 000: the mean squared
    # deviation of the shares from the predictive coverage is the derived variance (Student t
    # on the mean, alpha 1e-6), and the binomial variance alone (no fit term) is rejected, as
    # is a fit term of half its variance (about 9 standard errors off; the right one about 1,
    # n large enough for the first-order formula).
    from lielib.symbolic import check
    rng = np.random.default_rng(5)
    R, n, N, d = 1000, 1000, 10000, 3
    shares = []
    for _ in range(R // 100):
        z = rng.standard_normal((100, n + N, d))
        fit, new = z[:, :n], z[:, n:]
        mu = fit.mean(axis=1, keepdims=True)
        L = np.linalg.cholesky(np.einsum("rni,rnj->rij", fit - mu, fit - mu) / (n - 1))
        w = np.linalg.solve(L, np.swapaxes(new - mu, 1, 2))
        shares.append(np.mean(np.sum(w * w, axis=1) <= stats.chi2.ppf(0.95, d), axis=1))
    shares = np.concatenate(shares)
    p = C.predictive_coverage(0.95, d, n)
    f = check.formula("test.coverage_spread", "spread of a fitted region's share", "yu2023kinematic",
                      "eq. (16)")
    check.replicates(f, (shares - p)[:, None] ** 2, [C.coverage_spread(0.95, d, n, N) ** 2])
    with pytest.raises(check.CheckFailed):
        check.replicates(f, (shares - p)[:, None] ** 2, [p * (1 - p) / N])
    # a fit term with the Wishart variance halved (1 / m instead of 2 / m) is rejected too
    half = p * (1 - p) / N + C.fitted_coverage_sd(0.95, d, n) ** 2 / 2
    with pytest.raises(check.CheckFailed):
        check.replicates(f, (shares - p)[:, None] ** 2, [half])


def test_coverage_spread_bad_input():
    with pytest.raises(ValueError, match="level"):
        C.coverage_spread(1.5, 3, 100, 100)
    with pytest.raises(ValueError, match="n_fit"):
        C.coverage_band(0.95, 6, 6, 100)
    with pytest.raises(ValueError, match="ddof"):
        C.predictive_coverage(0.95, 3, 100, ddof=2)
    with pytest.raises(ValueError, match="n_test"):
        C.coverage_spread(0.95, 3, 100, 0)


def test_region_coverage_is_batched_and_matches_the_single_regions(rng, table1_dq):
    fits = np.stack([table1_dq, table1_dq[::-1]])          # two experiments, same set
    test = dualquat.from_matrix(uncertainty.sample(dualquat.to_matrix(table1_dq[0]),
                                                   np.diag([1.0] * 3 + [0.01] * 3) ** 2, 50, rng))
    cov = C.region_coverage(fits, test)
    for name in C.REGIONS:
        assert cov[name].shape == (2,)
        assert cov[name][0] == pytest.approx(cov[name][1], abs=1e-12)
    kc = C.kinematic_confidence(table1_dq)
    in_r, in_r0 = kc.contains(test)
    assert cov["kinematic"][0] == pytest.approx(np.mean(in_r & in_r0))
    assert cov["kinematic_r"][0] == pytest.approx(np.mean(in_r))
    region = C.rtcl(C.rtcl_parameters(*C.yu2023_parameters(table1_dq)))
    inside = region.contains(C.rtcl_parameters(*C.yu2023_parameters(test)))
    assert cov["rtcl"][0] == pytest.approx(np.mean(inside))
    T = dualquat.to_matrix(table1_dq)
    M = uncertainty.mean(T)
    d2 = uncertainty.mahalanobis(dualquat.to_matrix(test), M, uncertainty.covariance(T, M)) ** 2
    assert cov["se3"][0] == pytest.approx(np.mean(d2 <= stats.chi2.ppf(0.95, 6)))


def test_region_coverage_bad_input(table1_dq):
    with pytest.raises(ValueError, match="at least 7"):
        C.region_coverage(table1_dq[:6], table1_dq)
    with pytest.raises(ValueError, match="unit dual quaternions"):
        C.region_coverage(table1_dq, 3.0 * table1_dq)
    with pytest.raises(ValueError, match="side"):
        C.region_coverage(table1_dq, table1_dq, side="up")
    flat = np.repeat(table1_dq[:1], 7, axis=0)
    with pytest.raises(ValueError, match="degenerate"):
        C.region_coverage(flat, table1_dq)


def test_mahalanobis2_does_not_depend_on_units(rng):
    # Rotations in rad and translations in mm: eigenvalues 1e-10 ... 1e2, far from degenerate.
    A = rng.standard_normal((6, 6))
    corr = A @ A.T + 6 * np.eye(6)
    x = rng.standard_normal((20, 6))
    reference = np.einsum("ni,ij,nj->n", x, np.linalg.inv(corr), x)
    units = np.array([1e-5, 2e-5, 1e-5, 3.0, 5.0, 10.0])
    cov = corr * np.outer(units, units)
    assert np.linalg.eigvalsh(cov)[0] < 1e-12 * np.linalg.eigvalsh(cov)[-1]
    np.testing.assert_allclose(C.mahalanobis2(x * units, cov), reference, rtol=1e-12)
    with pytest.raises(ValueError, match="degenerate"):
        C.mahalanobis2(x, np.outer(units, units))  # rank one
