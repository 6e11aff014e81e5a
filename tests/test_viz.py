"""lielib.viz: the geometry behind the pictures, the figures, and the recorded meshcat scenes."""

import math
import os

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import umsgpack  # noqa: E402

from lielib import se3, so3, viz  # noqa: E402
from lielib.viz import scene as sc  # noqa: E402


def random_cov(rng, n=3, scales=(0.5, 0.2, 0.05)):
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return Q @ np.diag(np.asarray(scales[:n]) ** 2) @ Q.T


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


# -- confidence radius ------------------------------------------------------------------------


@pytest.mark.parametrize("level", [0.5, 0.6827, 0.9, 0.95, 0.99])
def test_confidence_radius_against_closed_form_chi_square(level):
    """P(chi2_k <= r^2) in closed form for k = 1, 2, 3 (independent of scipy)."""
    r1, r2, r3 = (viz.confidence_radius(level, k) for k in (1, 2, 3))
    assert math.erf(r1 / math.sqrt(2)) == pytest.approx(level, abs=1e-12)
    assert 1 - math.exp(-r2 ** 2 / 2) == pytest.approx(level, abs=1e-12)
    cdf3 = math.erf(r3 / math.sqrt(2)) - math.sqrt(2 / math.pi) * r3 * math.exp(-r3 ** 2 / 2)
    assert cdf3 == pytest.approx(level, abs=1e-12)


def test_confidence_radius_known_values():
    # Yu et al. (2023) eq. (16): alpha^2 = 7.815 at 95 % with 3 dof; STACK.md: 3.548 in 6-d.
    assert viz.confidence_radius(0.95, 3) ** 2 == pytest.approx(7.815, abs=5e-4)
    assert viz.confidence_radius(0.95, 6) == pytest.approx(3.548, abs=5e-4)
    assert viz.confidence_radius(0.95, 2) == pytest.approx(2.4477, abs=1e-4)


@pytest.mark.parametrize("level, dim", [(0.0, 3), (1.0, 3), (1.2, 3), (-0.1, 2), (0.95, 0),
                                        (0.95, 2.5)])
def test_confidence_radius_rejects_bad_level_or_dim(level, dim):
    with pytest.raises(ValueError, match="level|dim"):
        viz.confidence_radius(level, dim)


def test_monte_carlo_fraction_inside_matches_level(rng):
    for n in (2, 3):
        cov = random_cov(rng, n)
        mean = rng.standard_normal(n)
        x = rng.multivariate_normal(mean, cov, size=20000)
        for level in (0.5, 0.95):
            frac = viz.inside(x, mean, cov, level).mean()
            assert abs(frac - level) < 4 * math.sqrt(level * (1 - level) / len(x))


# -- ellipsoid axes and points ----------------------------------------------------------------


def test_axes_and_radii_of_a_diagonal_covariance():
    radii, axes = viz.ellipsoid_axes(np.diag([4.0, 1.0, 9.0]), 0.95)
    r = math.sqrt(7.814727903251178)
    np.testing.assert_allclose(radii, r * np.array([3.0, 2.0, 1.0]), rtol=1e-12)
    np.testing.assert_allclose(np.abs(axes), np.eye(3)[:, [2, 0, 1]], atol=1e-12)
    assert np.linalg.det(axes) == pytest.approx(1.0)


def test_axes_and_radii_of_a_rotated_covariance(rng):
    for _ in range(20):
        R = so3.random(rng)
        lam = np.sort(rng.uniform(0.01, 1.0, 3))[::-1]
        cov = R @ np.diag(lam) @ R.T
        radii, axes = viz.ellipsoid_axes(cov, 0.9)
        r = viz.confidence_radius(0.9, 3)
        np.testing.assert_allclose(radii, r * np.sqrt(lam), rtol=1e-10)
        # Each axis is an eigenvector, up to sign, and the axes form a rotation.
        np.testing.assert_allclose(np.abs(axes.T @ R), np.eye(3), atol=1e-8)
        assert np.linalg.det(axes) == pytest.approx(1.0)
        # The tips of the semi-axes sit on the ellipsoid.
        tips = (axes * radii).T
        np.testing.assert_allclose(viz.mahalanobis2(tips, np.zeros(3), cov), r ** 2, rtol=1e-10)


def test_axes_are_batched_and_dim_overrides_the_radius(rng):
    covs = np.stack([random_cov(rng) for _ in range(4)]).reshape(2, 2, 3, 3)
    radii, axes = viz.ellipsoid_axes(covs)
    assert radii.shape == (2, 2, 3) and axes.shape == (2, 2, 3, 3)
    assert np.all(np.diff(radii, axis=-1) <= 0)
    np.testing.assert_allclose(np.linalg.det(axes), 1.0)
    block = covs[0, 0, :2, :2]
    r2d, _ = viz.ellipsoid_axes(block, 0.95)
    r3d, _ = viz.ellipsoid_axes(block, 0.95, dim=3)
    np.testing.assert_allclose(r3d / r2d, viz.confidence_radius(0.95, 3)
                               / viz.confidence_radius(0.95, 2))


def test_a_singular_covariance_gives_a_flat_ellipsoid():
    radii, axes = viz.ellipsoid_axes(np.diag([1.0, 1.0, 0.0]))
    # a zero eigenvalue comes back as rounding (a few eps of the largest), its radius as the root
    assert radii[-1] <= radii[0] * np.sqrt(3 * np.finfo(float).eps)
    np.testing.assert_allclose(np.abs(axes[:, 2]), [0.0, 0.0, 1.0])


def test_ellipsoid_points_lie_on_the_ellipsoid_and_touch_its_bounding_box(rng):
    cov, mean = random_cov(rng), rng.standard_normal(3)
    X = viz.ellipsoid_points(mean, cov, 0.95, n_lat=201, n_lon=401)
    assert X.shape == (201, 401, 3)
    r = viz.confidence_radius(0.95, 3)
    np.testing.assert_allclose(viz.mahalanobis2(X, mean, cov), r ** 2, rtol=1e-10)
    # Support function of an ellipsoid: max over it of x_k is mean_k + r sqrt(cov_kk).
    half = r * np.sqrt(np.diag(cov))
    tol = 2e-3 * half.max()
    np.testing.assert_allclose(X.reshape(-1, 3).max(axis=0), mean + half, rtol=0, atol=tol)
    np.testing.assert_allclose(X.reshape(-1, 3).min(axis=0), mean - half, rtol=0, atol=tol)


@pytest.mark.parametrize("dim", [2, 3])
def test_ellipse_points_are_closed_and_at_the_radius_of_dim(rng, dim):
    cov, mean = random_cov(rng, 2), rng.standard_normal(2)
    e = viz.ellipse_points(mean, cov, 0.95, dim=dim, n=91)
    assert e.shape == (91, 2)
    np.testing.assert_allclose(e[0], e[-1], atol=1e-12)
    np.testing.assert_allclose(viz.mahalanobis2(e, mean, cov),
                               viz.confidence_radius(0.95, dim) ** 2, rtol=1e-10)


# -- projections ------------------------------------------------------------------------------


@pytest.mark.parametrize("plane, idx", [("xy", (0, 1)), ("xz", (0, 2)), ("yz", (1, 2)),
                                        ("zx", (2, 0)), ((2, 1), (2, 1))])
def test_projection_keeps_the_coordinates_and_their_block(rng, plane, idx):
    cov, mean = random_cov(rng), rng.standard_normal(3)
    m2, c2 = viz.project(mean, cov, plane)
    np.testing.assert_array_equal(m2, mean[list(idx)])  # selected entries, copied exactly
    np.testing.assert_array_equal(c2, cov[np.ix_(idx, idx)])


def test_projection_of_the_ellipsoid_is_the_block_ellipse_with_the_3d_radius(rng):
    """The shadow: every projected point is inside, and the boundary is reached."""
    cov, mean = random_cov(rng), rng.standard_normal(3)
    X = viz.ellipsoid_points(mean, cov, 0.95, n_lat=301, n_lon=601).reshape(-1, 3)
    r = viz.confidence_radius(0.95, 3)
    for plane in ("xy", "xz", "yz"):
        i, j = viz.plane_indices(plane)
        m2, c2 = viz.project(mean, cov, plane)
        d2 = viz.mahalanobis2(X[:, [i, j]], m2, c2)
        assert d2.max() <= r ** 2 * (1 + 1e-9)
        assert d2.max() == pytest.approx(r ** 2, rel=1e-4)


def test_projected_samples_have_the_projected_covariance(rng):
    cov, mean = random_cov(rng), rng.standard_normal(3)
    x = rng.multivariate_normal(mean, cov, size=40000)
    m2, c2 = viz.project(mean, cov, "xz")
    np.testing.assert_allclose(np.cov(x[:, [0, 2]].T), c2, atol=5 * np.abs(c2).max() / 200)
    np.testing.assert_allclose(x[:, [0, 2]].mean(axis=0), m2, atol=0.02)


@pytest.mark.parametrize("plane", ["xx", "ab", (0, 0), (0, 3), "xyz"])
def test_bad_planes_are_rejected(plane):
    with pytest.raises(ValueError, match="plane"):
        viz.plane_indices(plane)


# -- bad covariances and means ----------------------------------------------------------------


@pytest.mark.parametrize("cov, match", [
    ([[1.0, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], "symmetric"),
    (np.diag([1.0, -0.5, 1.0]), "positive semi-definite"),
    (np.ones((3, 2)), r"shape \(3, 2\)"),
    (np.eye(2), r"shape \(2, 2\)"),
    (np.full((3, 3), np.nan), "NaN"),
])
def test_bad_covariances_raise_clear_errors(cov, match):
    with pytest.raises(ValueError, match=match):
        viz.ellipsoid_points(np.zeros(3), cov)
    with pytest.raises(ValueError, match=match):
        viz.project(np.zeros(3), cov, "xy")


def test_bad_input_elsewhere():
    with pytest.raises(ValueError, match="symmetric"):
        viz.ellipsoid_axes([[1.0, 2.0], [0.0, 1.0]])
    with pytest.raises(ValueError, match="n, n"):
        viz.ellipsoid_axes(np.ones(3))
    with pytest.raises(ValueError, match=r"mean must have shape \(\.\.\., 3\)"):
        viz.ellipsoid_points(np.zeros(2), np.eye(3))
    with pytest.raises(ValueError, match="singular"):
        viz.mahalanobis2(np.zeros(3), np.zeros(3), np.diag([1.0, 1.0, 0.0]))
    with pytest.raises(ValueError, match="non-zero"):
        viz.arc_points(np.zeros(3), 1.0)


# -- frames, chains, arcs ---------------------------------------------------------------------


def test_frame_segments_run_along_the_columns_of_R(rng):
    T = se3.random(rng, (2, 5))
    seg = viz.frame_segments(T, 0.3)
    assert seg.shape == (2, 5, 3, 2, 3)
    np.testing.assert_allclose(seg[..., 0, :], np.broadcast_to(T[..., None, :3, 3], (2, 5, 3, 3)))
    np.testing.assert_allclose(seg[..., 1, :] - seg[..., 0, :],
                               0.3 * np.swapaxes(T[..., :3, :3], -1, -2))


def test_chain_segments_join_consecutive_origins(rng):
    T = se3.random(rng, 4)
    links = viz.chain_segments(T)
    np.testing.assert_allclose(links[:, 0], T[:-1, :3, 3])
    np.testing.assert_allclose(links[:, 1], T[1:, :3, 3])
    with pytest.raises(ValueError, match="at least two"):
        viz.chain_segments(T[:1])


def test_arc_turns_about_its_axis_by_the_right_hand_rule(rng):
    axis = rng.standard_normal(3)
    a = axis / np.linalg.norm(axis)
    c = rng.standard_normal(3)
    p = viz.arc_points(axis, 1.2, center=c, radius=0.5)
    np.testing.assert_allclose(np.linalg.norm(p - c, axis=1), 0.5)
    np.testing.assert_allclose((p - c) @ a, 0.0, atol=1e-12)
    # The last point is the first turned by Exp(1.2 a).
    np.testing.assert_allclose(so3.exp(1.2 * a) @ (p[0] - c), p[-1] - c, atol=1e-12)


# -- matplotlib -------------------------------------------------------------------------------


def test_set_equal_aspect_makes_a_cube_around_the_data():
    ax = viz.axes3d()
    viz.plot_points(ax, np.array([[0.0, 0.0, 0.0], [4.0, 1.0, 0.5]]))
    viz.set_equal_aspect(ax)
    lims = np.array([ax.get_xlim3d(), ax.get_ylim3d(), ax.get_zlim3d()])
    widths = lims[:, 1] - lims[:, 0]
    np.testing.assert_allclose(widths, widths[0])
    assert np.all(lims[:, 0] <= [0.0, 0.0, 0.0]) and np.all(lims[:, 1] >= [4.0, 1.0, 0.5])
    np.testing.assert_allclose(ax.get_box_aspect() / ax.get_box_aspect()[0], 1.0)


def test_plot_frame_draws_x_red_y_green_z_blue(rng):
    ax = viz.axes3d()
    T = se3.random(rng, 3)
    artists = viz.plot_frame(ax, T, 0.5, label=["a", "b", "c"], axis_labels=True)
    lines = artists[:3]
    for k, col in enumerate(lines):
        np.testing.assert_allclose(col.get_colors()[0][:3],
                                   matplotlib.colors.to_rgb(viz.AXIS_COLORS[k]))
        segs = np.array(col._segments3d)
        np.testing.assert_allclose(segs[:, 1] - segs[:, 0], 0.5 * T[:, :3, k])
    texts = [a.get_text() for a in artists[3:]]
    assert "{a}" in texts and "$z_{c}$" in texts


def test_plotting_needs_a_3d_axes_and_valid_options(rng):
    fig, ax2 = plt.subplots()
    with pytest.raises(ValueError, match="3-d axes"):
        viz.plot_frame(ax2, np.eye(4))
    ax = viz.axes3d()
    with pytest.raises(ValueError, match="style"):
        viz.plot_ellipsoid(ax, np.zeros(3), np.eye(3), style="dots")
    with pytest.raises(ValueError, match="labels for"):
        viz.plot_frame(ax, se3.random(rng, 2), label=["only one"])
    with pytest.raises(ValueError, match="rotation"):
        viz.plot_frame(ax, np.ones((4, 4)))


def test_plot_projections_draws_each_shadow_on_one_scale(rng):
    cov, mean = random_cov(rng), rng.standard_normal(3)
    fig, axes = viz.plot_projections(mean, cov, points=rng.multivariate_normal(mean, cov, 50))
    assert len(axes) == 3
    r = viz.confidence_radius(0.95, 3)
    for ax, plane in zip(axes, ("xz", "yz", "xy")):
        m2, c2 = viz.project(mean, cov, plane)
        outline = ax.lines[0].get_xydata()
        np.testing.assert_allclose(viz.mahalanobis2(outline, m2, c2), r ** 2, rtol=1e-9)
    widths = [np.diff(ax.get_xlim())[0] for ax in axes] + [np.diff(ax.get_ylim())[0] for ax in axes]
    np.testing.assert_allclose(widths, widths[0])


def test_plot_banana_reports_the_fractions_inside(rng):
    mean = se3.random(rng)
    cov = np.diag([0.02, 0.02, 0.01, 0.01, 0.01, 0.3]) ** 2
    xi = rng.multivariate_normal(np.zeros(6), cov, size=2000)
    fig, (ax_t, ax_xi) = viz.plot_banana(se3.plus(mean, xi), mean, cov)
    # Sampled in exponential coordinates: their rho part is Gaussian with cov_rho.
    label = ax_xi.get_legend().get_texts()[1].get_text()
    frac = float(label.split("(")[1].split(" %")[0]) / 100
    assert abs(frac - 0.95) < 4 * math.sqrt(0.95 * 0.05 / 2000)
    assert "inside" in ax_t.get_legend().get_texts()[1].get_text()


# -- meshcat scenes ---------------------------------------------------------------------------


def decoded(scene):
    return [umsgpack.unpackb(c) for c in scene.commands]


def matrix(cmd):
    return np.array(cmd["matrix"], dtype=float).reshape(4, 4).T   # meshcat sends column-major


def test_align_y_turns_y_onto_the_direction(rng):
    d = np.concatenate([rng.standard_normal((20, 3)), [[0, 1, 0], [0, -2, 0], [1e-14, -1, 0]]])
    R = sc._align_y(d)
    np.testing.assert_allclose(R @ [0.0, 1.0, 0.0], d / np.linalg.norm(d, axis=1, keepdims=True),
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0)


def test_scene_ellipsoid_has_the_axes_radii_and_mean(rng):
    cov, mean = random_cov(rng), rng.standard_normal(3)
    scene = viz.Scene().ellipsoid("e", mean, cov, level=0.9)
    cmds = decoded(scene)
    obj = next(c for c in cmds if c["type"] == "set_object" and c["path"] == "/meshcat/e/surface")
    pose = matrix(next(c for c in cmds if c["type"] == "set_transform"
                       and c["path"] == "/meshcat/e/surface"))
    radii, axes = viz.ellipsoid_axes(cov, 0.9)
    intrinsic = np.array(obj["object"]["object"]["matrix"]).reshape(4, 4)
    np.testing.assert_allclose(np.diag(intrinsic)[:3], radii, rtol=1e-6)
    np.testing.assert_allclose(pose[:3, :3], axes, atol=1e-6)
    np.testing.assert_allclose(pose[:3, 3], mean, atol=1e-6)


def test_scene_frame_arrows_point_along_the_axes(rng):
    T = se3.random(rng)
    cmds = decoded(viz.Scene().frame("f", T, scale=0.4))
    poses = {c["path"]: matrix(c) for c in cmds if c["type"] == "set_transform"}
    np.testing.assert_allclose(poses["/meshcat/f"], T, atol=1e-6)
    colors = {c["path"]: c["object"]["materials"][0]["color"] for c in cmds
              if c["type"] == "set_object"}
    for k, axis in enumerate("xyz"):
        shaft = poses[f"/meshcat/f/{axis}/shaft"]
        np.testing.assert_allclose(shaft[:3, :3] @ [0, 1, 0], np.eye(3)[k], atol=1e-6)
        assert colors[f"/meshcat/f/{axis}/head"] == int(viz.AXIS_COLORS[k][1:], 16)


def test_scene_chain_attaches_each_link_to_its_frame(rng):
    T = se3.random(rng, 4)
    cmds = decoded(viz.Scene().chain("arm", T))
    poses = {c["path"]: matrix(c) for c in cmds if c["type"] == "set_transform"}
    for i in range(3):
        link = poses[f"/meshcat/arm/frame{i}/link"]           # in frame i, y scaled by length
        world = T[i] @ link
        np.testing.assert_allclose(world[:3, :3] @ [0, 0.5, 0] + world[:3, 3], T[i + 1, :3, 3],
                                   atol=1e-5)
        np.testing.assert_allclose(world[:3, :3] @ [0, -0.5, 0] + world[:3, 3], T[i, :3, 3],
                                   atol=1e-5)


def test_animations_key_only_what_moves():
    q = np.zeros((30, 3))
    q[:, 1] = np.linspace(-1.0, 1.0, 30)
    lengths = [0.5, 0.4]
    base = np.broadcast_to(np.eye(4), (30, 4, 4))
    elbow = se3.from_rt(np.eye(3), [lengths[0], 0, 0]) @ se3.exp(np.c_[np.zeros((30, 5)), q[:, 1]])
    tool = elbow @ se3.from_rt(np.eye(3), [lengths[1], 0, 0])
    scene = viz.Scene(fps=15).animate_chain("arm", np.stack([base, elbow, tool], axis=1))
    last = decoded(scene)[-1]
    assert last["type"] == "set_animation"
    assert last["options"]["loopMode"] == 2201 and math.isinf(last["options"]["repetitions"])
    clips = {a["path"]: a["clip"] for a in last["animations"]}
    # The base never moves and every link is rigid in its frame: only two frames are keyed.
    assert sorted(clips) == ["/meshcat/arm/frame1", "/meshcat/arm/frame2"]
    clip = clips["/meshcat/arm/frame1"]
    assert clip["fps"] == 15
    keys = {t["name"]: t["keys"] for t in clip["tracks"]}
    assert len(keys[".position"]) == 30 and len(keys[".quaternion"]) == 30
    # three.js quaternions are (x, y, z, w): a turn of q about z.
    np.testing.assert_allclose([k["value"][2] for k in keys[".quaternion"]], np.sin(q[:, 1] / 2),
                               atol=1e-6)


def test_animate_frame_follows_the_path_and_draws_its_trace():
    T0, T1 = np.eye(4), se3.exp([1.0, 0.5, 0.2, 0.0, 0.4, 1.0])
    path = se3.interpolate(T0, T1, np.linspace(0, 1, 12))
    scene = viz.Scene(loop="pingpong").animate_frame("tool", path)
    cmds = decoded(scene)
    trace = next(c for c in cmds if c["path"] == "/meshcat/tool_path")
    assert trace["object"]["object"]["type"] == "Line"
    anim = cmds[-1]
    assert anim["options"]["loopMode"] == 2202
    keys = {t["name"]: t["keys"] for t in anim["animations"][0]["clip"]["tracks"]}
    np.testing.assert_allclose([k["value"] for k in keys[".position"]], path[:, :3, 3], atol=1e-6)


def test_scene_bad_input():
    with pytest.raises(ValueError, match="loop"):
        viz.Scene(loop="forever")
    with pytest.raises(ValueError, match="differ"):
        viz.Scene(camera=(1, 1, 1), target=(1, 1, 1))
    with pytest.raises(ValueError, match="grid"):
        viz.Scene(grid=(1.0, 0.0))
    scene = viz.Scene()
    with pytest.raises(ValueError, match="at least two"):
        scene.animate_frame("f", np.eye(4)[None])
    with pytest.raises(ValueError, match="n_frames, n_links"):
        scene.animate_chain("c", np.eye(4)[None])
    with pytest.raises(ValueError, match="colours for"):
        scene.points("p", np.zeros((5, 3)), color=np.zeros((4, 3)))
    with pytest.raises(ValueError, match="positive semi-definite"):
        scene.ellipsoid("e", np.zeros(3), -np.eye(3))
    with pytest.raises(ValueError, match="rotation"):
        scene.frame("f", np.ones((4, 4)))


def test_pages_inline_the_viewer_or_load_the_books_copy(monkeypatch, tmp_path):
    scene = viz.Scene(title='a "quoted" & titled scene').frame("f")
    viewer = sc.VIEWER_JS.read_text(encoding="utf-8")
    standalone = scene.save(tmp_path / "s.html").read_text(encoding="utf-8")
    assert viewer in standalone and "lielibReplay();" in standalone
    linked = scene.html(viewer="../js/main.min.js")
    assert viewer not in linked and '<script src="../js/main.min.js"></script>' in linked

    book = scene.iframe(sc.BOOK_VIEWER)
    assert book.startswith('<iframe class="lielib-scene"') and len(book) < 50_000
    assert "_static/meshcat/main.min.js" in book and viewer[:200] not in book
    assert 'title="a &quot;quoted&quot; &amp; titled scene"' in book

    monkeypatch.setenv(sc.VIEWER_ENV, sc.BOOK_VIEWER)
    assert scene._repr_html_() == book
    monkeypatch.delenv(sc.VIEWER_ENV)
    assert len(scene._repr_html_()) > len(viewer)


def test_the_sphinx_extension_sets_the_viewer_and_checks_pages(monkeypatch, tmp_path):
    from lielib.viz import sphinx as ext

    warnings = []
    monkeypatch.setattr(ext.logger, "warning", lambda msg, **kw: warnings.append(msg))
    monkeypatch.delenv(sc.VIEWER_ENV, raising=False)

    class App:
        confdir = str(tmp_path)

        class config:
            html_static_path = ["assets"]

        handlers = {}

        def connect(self, event, fn):
            self.handlers[event] = fn

        def handler(self, *args):
            self.handlers["html-page-context"](*args)

    app = App()
    ext.setup(app)
    assert os.environ[sc.VIEWER_ENV] == sc.BOOK_VIEWER
    app.handlers["build-finished"](app, None)
    assert sc.VIEWER_ENV not in os.environ
    page = {"body": viz.Scene().iframe(sc.BOOK_VIEWER)}
    app.handler(app, "p", "page.html", page, None)
    assert len(warnings) == 1 and "make assets" in warnings[0]
    (tmp_path / "assets" / "meshcat").mkdir(parents=True)
    (tmp_path / "assets" / "meshcat" / "main.min.js").write_text("//")
    app.handler(app, "p", "page.html", page, None)
    app.handler(app, "q", "page.html", {"body": "<p>no scene</p>"}, None)
    assert len(warnings) == 1
    app.handler(app, "p", "page.html", {"body": viz.Scene().iframe()}, None)
    assert len(warnings) == 2 and "inlines" in warnings[1]
