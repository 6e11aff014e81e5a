"""matplotlib figures of frames, chains and uncertainty, in the book's style.

Every function draws into an axes it is given (3-d ones from :func:`axes3d`) and returns the
artists it made, except the figure-level :func:`plot_projections` and :func:`plot_banana`, which
return ``(fig, axes)``. Poses are (4, 4) matrices ``[[R, t], [0, 1]]`` (batched where a function
says so); covariances of poses are 6 x 6 in the order ``(rho, phi)`` with right (body)
perturbations ``T Exp(xi)``. Frame axes are x red, y green, z blue (:mod:`lielib.viz.style`).
"""

import numpy as np
from mpl_toolkits.mplot3d.art3d import Line3DCollection

from .. import _check, se3
from . import geometry as geo
from .style import (AXIS_COLORS, ELLIPSOID_COLOR, LEVEL, LINK_COLOR, SAMPLE_COLOR,
                    VECTOR_COLOR)

__all__ = [
    "RC", "apply_style", "axes3d", "set_equal_aspect",
    "plot_frame", "plot_chain", "plot_points", "plot_vector", "plot_rotation_axis",
    "plot_ellipsoid", "plot_ellipse", "plot_projections", "plot_pose_samples", "plot_banana",
]

#: rcParams of the book's figures (see :func:`apply_style`).
RC = {
    "figure.dpi": 110,
    "savefig.dpi": 150,
    "font.size": 10,
    "axes.titlesize": 10,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "legend.fontsize": 8,
    "legend.framealpha": 0.8,
}


def apply_style():
    """Use the book's rcParams for the figures that follow (a chapter calls it once)."""
    import matplotlib as mpl

    mpl.rcParams.update(RC)
    # In a notebook, figures go out at twice the screen resolution ("retina", 220 dpi): sharp
    # on a high-density screen and at print resolution in the book's PDF.
    try:
        from IPython import get_ipython
        from matplotlib_inline.backend_inline import set_matplotlib_formats
    except ImportError:
        return
    if get_ipython() is not None:
        set_matplotlib_formats("retina")


def _require_3d(ax, what):
    if getattr(ax, "name", None) != "3d":
        raise ValueError(f"{what} draws into a 3-d axes; make one with lielib.viz.axes3d()")


def axes3d(ax=None, figsize=(5.0, 5.0), ortho=True, labels=("x", "y", "z"), title=None):
    """A 3-d axes in the book's style (orthographic projection, labelled axes); new figure if
    ``ax`` is None, else ``ax`` restyled."""
    import matplotlib.pyplot as plt

    if ax is None:
        ax = plt.figure(figsize=figsize).add_subplot(projection="3d")
    _require_3d(ax, "axes3d")
    if ortho:
        ax.set_proj_type("ortho")
    from matplotlib.ticker import MaxNLocator

    # A 3-d axes' default ticks crowd into each other once the box is small.
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(5))
    if labels:
        ax.set_xlabel(labels[0])
        ax.set_ylabel(labels[1])
        ax.set_zlabel(labels[2])
    if title:
        ax.set_title(title)
    return ax


def set_equal_aspect(ax, margin=0.05):
    """Equal scale on the three axes: a cube of limits around what is drawn, a cubic box.

    Call it after drawing; a sphere then looks round and a frame's axes look orthogonal.
    """
    _require_3d(ax, "set_equal_aspect")
    lims = np.array([ax.get_xlim3d(), ax.get_ylim3d(), ax.get_zlim3d()])
    center = lims.mean(axis=1)
    half = (1.0 + margin) * 0.5 * np.max(lims[:, 1] - lims[:, 0])
    ax.set_xlim3d(center[0] - half, center[0] + half)
    ax.set_ylim3d(center[1] - half, center[1] + half)
    ax.set_zlim3d(center[2] - half, center[2] + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))


def _segments(ax, segments, colors, **kw):
    col = Line3DCollection(segments, colors=colors, **kw)
    ax.add_collection3d(col, autolim=True)
    return col


def plot_frame(ax, T, scale=1.0, label=None, axis_labels=False, alpha=1.0, linewidth=2.0):
    """Triads of frames: axis k from ``t`` to ``t + scale R[:, k]`` in x red, y green, z blue.

    ``T`` is one pose (4, 4) or a batch (..., 4, 4); ``label`` (a string, or one per frame)
    is written near the origin, and with ``axis_labels`` the tips read ``x_label`` and so on.
    """
    _require_3d(ax, "plot_frame")
    seg = geo.frame_segments(T, scale).reshape(-1, 3, 2, 3)
    artists = [_segments(ax, seg[:, k], AXIS_COLORS[k], alpha=alpha, linewidth=linewidth)
               for k in range(3)]
    if label is not None:
        labels = [label] if isinstance(label, str) else list(label)
        if len(labels) != len(seg):
            raise ValueError(f"label: {len(labels)} labels for {len(seg)} frames")
        for s, text in zip(seg, labels):
            origin = s[0, 0]
            # Off the diagonal opposite the axes, so the name never sits on an axis.
            where = origin - 0.18 * ((s[:, 1] - origin).sum(axis=0))
            artists.append(ax.text(*where, f"{{{text}}}", ha="center", va="center"))
            if axis_labels:
                for k, name in enumerate("xyz"):
                    tip = origin + 1.12 * (s[k, 1] - origin)
                    artists.append(ax.text(*tip, f"${name}_{{{text}}}$", color=AXIS_COLORS[k],
                                           ha="center", va="center", fontsize=8))
    return artists


def plot_chain(ax, T, labels=None, scale=0.3, link_color=LINK_COLOR, linewidth=2.5, **kw):
    """A kinematic chain: the frames ``T[i]`` (n, 4, 4) and the links between their origins."""
    _require_3d(ax, "plot_chain")
    links = geo.chain_segments(T)
    artists = [_segments(ax, links, link_color, linewidth=linewidth, alpha=0.8)]
    _, t = se3.to_rt(T)
    artists.append(ax.scatter(*t.T, color=link_color, s=14, depthshade=False))
    return artists + plot_frame(ax, T, scale=scale, label=labels, **kw)


def plot_points(ax, p, color=SAMPLE_COLOR, size=6.0, alpha=0.6, label=None):
    """Points ``p`` (..., 3) in a 3-d axes, or (..., 2) in a 2-d one."""
    p = np.asarray(p, dtype=np.float64)
    n = 3 if getattr(ax, "name", None) == "3d" else 2
    p = _check.array(p, "p", (n,)).reshape(-1, n)
    kw = {"depthshade": False} if n == 3 else {}
    return ax.scatter(*p.T, color=color, s=size, alpha=alpha, label=label, linewidths=0, **kw)


def plot_vector(ax, v, origin=(0.0, 0.0, 0.0), color=VECTOR_COLOR, label=None, linewidth=2.0):
    """Arrows from ``origin`` to ``origin + v`` (both (..., 3), broadcast), labelled at the tip."""
    _require_3d(ax, "plot_vector")
    v = _check.array(v, "v", (3,))
    origin = _check.array(origin, "origin", (3,))
    o, v = (a.reshape(-1, 3) for a in np.broadcast_arrays(origin, v))
    q = ax.quiver(*o.T, *v.T, color=color, arrow_length_ratio=0.12, linewidth=linewidth)
    artists = [q]
    if label is not None:
        artists.append(ax.text(*(o[0] + 1.08 * v[0]), label, color=color))
    return artists


def plot_rotation_axis(ax, axis, angle, point=(0.0, 0.0, 0.0), length=1.0, radius=None,
                       color=VECTOR_COLOR, label=None):
    """A rotation: its axis through ``point`` (dashed behind, an arrow ahead) and an arc of
    ``angle`` radians about it, turning by the right-hand rule, with an arrowhead at its end."""
    _require_3d(ax, "plot_rotation_axis")
    axis = _check.array(axis, "axis", (3,))
    point = _check.array(point, "point", (3,))
    norm = np.linalg.norm(axis)
    if axis.ndim != 1 or norm < 1e-12:
        raise ValueError(f"axis must be one non-zero vector (3,), got {axis!r}")
    a = axis / norm
    radius = 0.3 * length if radius is None else radius
    back = np.stack([point - 0.5 * length * a, point])
    artists = ax.plot(*back.T, color=color, linestyle="--", linewidth=1.2)
    artists += plot_vector(ax, length * a, point, color=color, label=label)
    arc = geo.arc_points(a, angle, point + 0.6 * length * a, radius)
    artists += ax.plot(*arc.T, color=color, linewidth=1.5)
    tangent = arc[-1] - arc[-2]
    head = 0.15 * radius * tangent / max(np.linalg.norm(tangent), 1e-300)
    artists.append(ax.quiver(*(arc[-1] - head), *head, color=color, arrow_length_ratio=1.0,
                             linewidth=1.5))
    return artists


def plot_ellipsoid(ax, mean, cov, level=LEVEL, style="surface", color=ELLIPSOID_COLOR,
                   alpha=None, principal_axes=False, label=None):
    """The ``level`` confidence ellipsoid of ``N(mean, cov)`` in 3-d (radius from chi-square
    with 3 degrees of freedom), as a ``'surface'`` or a ``'wireframe'``; ``principal_axes`` adds
    its semi-axes."""
    _require_3d(ax, "plot_ellipsoid")
    X = geo.ellipsoid_points(mean, cov, level)
    if style == "surface":
        art = ax.plot_surface(*np.moveaxis(X, -1, 0), color=color, linewidth=0, shade=True,
                              alpha=0.3 if alpha is None else alpha, label=label)
    elif style == "wireframe":
        art = ax.plot_wireframe(*np.moveaxis(X, -1, 0), color=color, rstride=2, cstride=3,
                                linewidth=0.6, alpha=0.7 if alpha is None else alpha, label=label)
    else:
        raise ValueError(f"style must be 'surface' or 'wireframe', got {style!r}")
    artists = [art]
    if principal_axes:
        radii, axes = geo.ellipsoid_axes(cov, level)
        m = np.asarray(mean, dtype=np.float64)
        seg = np.stack([m - (axes * radii).T, m + (axes * radii).T], axis=1)
        artists.append(_segments(ax, seg, color, linewidth=1.0, linestyles="--"))
    return artists


def plot_ellipse(ax, mean, cov, level=LEVEL, dim=2, color=ELLIPSOID_COLOR, fill=True,
                 alpha=0.25, label=None, principal_axes=False):
    """The ``level`` confidence ellipse of a 2-d ``N(mean, cov)`` with the chi-square radius for
    ``dim`` degrees of freedom (``dim=3``: the shadow of a 3-d ellipsoid, see
    :func:`lielib.viz.geometry.project`)."""
    e = geo.ellipse_points(mean, cov, level, dim)
    artists = ax.plot(*e.T, color=color, linewidth=1.5, label=label)
    if fill:
        artists += ax.fill(*e.T, color=color, alpha=alpha, linewidth=0)
    if principal_axes:
        radii, axes = geo.ellipsoid_axes(cov, level, dim)
        m = np.asarray(mean, dtype=np.float64)
        for k in range(2):
            s = np.stack([m - radii[k] * axes[:, k], m + radii[k] * axes[:, k]])
            artists += ax.plot(*s.T, color=color, linewidth=0.8, linestyle="--")
    return artists


def plot_projections(mean, cov, level=LEVEL, points=None, planes=("xz", "yz", "xy"),
                     labels=("x", "y", "z"), axes=None, color=ELLIPSOID_COLOR, title=None,
                     principal_axes=True):
    """Three orthographic views of a 3-d confidence ellipsoid side by side, on one scale.

    Each view is the shadow of the ellipsoid of ``N(mean, cov)`` at ``level`` (radius from
    chi-square with 3 degrees of freedom) on a coordinate plane; ``points`` (n, 3), e.g. the data
    or samples, are projected with it. The default planes are those of Figs. 1 and 2 of Yu et al.
    (2023): r1-r3, r2-r3, r1-r2. Returns ``(fig, axes)``.
    """
    import matplotlib.pyplot as plt

    mean, cov = np.asarray(mean, dtype=np.float64), np.asarray(cov, dtype=np.float64)
    if axes is None:
        fig, axes = plt.subplots(1, len(planes), figsize=(3.3 * len(planes), 3.4),
                                 layout="constrained")
    else:
        fig = axes[0].figure
    if points is not None:
        points = _check.array(points, "points", (3,)).reshape(-1, 3)
    extents = []
    for ax, plane in zip(axes, planes):
        i, j = geo.plane_indices(plane)
        m2, c2 = geo.project(mean, cov, plane)
        shadow = geo.ellipse_points(m2, c2, level, dim=3)
        if points is not None:
            plot_points(ax, points[:, [i, j]], size=10, alpha=0.7)
            shadow = np.concatenate([shadow, points[:, [i, j]]])
        extents.append(shadow)
        plot_ellipse(ax, m2, c2, level, dim=3, color=color, principal_axes=principal_axes)
        ax.set_xlabel(labels[i])
        ax.set_ylabel(labels[j])
        ax.set_title(f"{labels[i]}–{labels[j]} plane")
    # One half-width for every view, so that the three shadows compare by eye.
    half = 1.08 * max(0.5 * np.ptp(e, axis=0).max() for e in extents)
    for ax, e in zip(axes, extents):
        c = 0.5 * (e.max(axis=0) + e.min(axis=0))
        ax.set_xlim(c[0] - half, c[0] + half)
        ax.set_ylim(c[1] - half, c[1] + half)
        ax.set_aspect("equal")
    if title:
        fig.suptitle(title)
    return fig, axes


def plot_pose_samples(ax, T, scale=0.1, points=True, frames=True, max_frames=150, alpha=0.5,
                      color=SAMPLE_COLOR):
    """A Monte Carlo cloud of poses (n, 4, 4): their positions and (the first ``max_frames``
    of) their frame axes, thin and translucent, so that the spread of orientation shows too."""
    _require_3d(ax, "plot_pose_samples")
    _, t = se3.to_rt(T)
    t = t.reshape(-1, 3)
    artists = []
    if points:
        artists.append(plot_points(ax, t, color=color, size=4.0, alpha=alpha))
    if frames:
        artists += plot_frame(ax, np.reshape(T, (-1, 4, 4))[:max_frames], scale=scale,
                              alpha=alpha, linewidth=0.8)
    return artists


def _fraction_inside(x, mean, cov, level):
    lam = np.linalg.eigvalsh(cov)
    if lam.min() <= 1e-12 * lam.max():
        return None
    return float(np.mean(geo.inside(x, mean, cov, level)))


def plot_banana(samples, mean, cov, level=LEVEL, plane="xy", axes=None, title=None):
    """Poses propagated through a chain, in two views, each with its first-order ellipse.

    ``samples`` (n, 4, 4) are draws of an uncertain pose, ``mean`` its nominal pose and ``cov``
    its first-order covariance (6 x 6, ``(rho, phi)``, right perturbation ``mean Exp(xi)``).

    Left, positions: to first order ``t(mean Exp(xi)) = t_mean + R_mean rho``, so the positions
    have covariance ``R_mean cov_rho R_mean^T``; when the rotations are uncertain the cloud bends
    (the "banana") and leaves that ellipsoid. Right, the same samples in exponential coordinates
    ``xi = Log(mean^-1 T)``: their ``rho`` part against the ellipse of ``cov_rho``. Each panel
    shows the shadow on ``plane`` of the 3-d ellipsoid at ``level`` and, in the legend, the
    fraction of samples inside that 3-d ellipsoid. Returns ``(fig, (ax_positions, ax_exp))``.
    """
    import matplotlib.pyplot as plt

    samples = _check.pose(samples, "samples").reshape(-1, 4, 4)
    R, t_mean = se3.to_rt(mean)
    cov = _check.covariance(cov, "cov", 6)
    if axes is None:
        fig, axes = plt.subplots(1, 2, figsize=(8.0, 3.8), layout="constrained")
    else:
        fig = axes[0].figure
    i, j = geo.plane_indices(plane)
    xi = se3.minus(mean, samples)
    panels = [
        (axes[0], samples[:, :3, 3], t_mean, R @ cov[:3, :3] @ R.T, "position t", "world"),
        (axes[1], xi[:, :3], np.zeros(3), cov[:3, :3], "exponential coordinates rho",
         "body of the mean"),
    ]
    for ax, x, m, c, name, where in panels:
        frac = _fraction_inside(x, m, c, level)
        inside = "" if frac is None else f" ({100 * frac:.1f} % inside)"
        plot_points(ax, x[:, [i, j]], size=4.0, alpha=0.35, label="samples")
        m2, c2 = geo.project(m, c, plane)
        plot_ellipse(ax, m2, c2, level, dim=3, label=f"first order, {100 * level:g} %{inside}")
        ax.set_xlabel(f"{name}: {'xyz'[i]} ({where})")
        ax.set_ylabel(f"{'xyz'[j]}")
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(loc="best")
    if title:
        fig.suptitle(title)
    return fig, axes
