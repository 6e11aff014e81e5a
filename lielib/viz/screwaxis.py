"""Drawing a screw: its axis as a line through the scene and an arrow along its direction.

Used with :class:`lielib.viz.Scene` (meshcat) and matplotlib 3-d axes alike; the axis is given
in Plücker coordinates (l, m), m = p x l (see :mod:`lielib.screw`).
"""

import numpy as np

from .. import _check, screw

__all__ = ["axis_segment", "scene_screw_axis", "plot_screw_axis"]

AXIS_COLOR = "#7b3294"


def axis_segment(l, m, half_length=1.0, center=None):
    """Two points (2, 3) on the line (l, m), ``half_length`` either side of its point nearest
    ``center`` (the origin by default)."""
    l = _check.unit(l, "l", 3)
    m = _check.array(m, "m", (3,))
    if l.shape != (3,) or m.shape != (3,):
        raise ValueError(f"axis_segment draws one line: l, m must be (3,), got {l.shape}, {m.shape}")
    p = screw.axis_point(l, m)
    if center is not None:
        c = _check.array(center, "center", (3,))
        p = p + np.dot(c - p, l) * l
    return np.stack([p - half_length * l, p + half_length * l])


def scene_screw_axis(scene, name, l, m, half_length=1.0, center=None, color=AXIS_COLOR):
    """Draw the screw axis (l, m) in ``scene``: the line, and an arrow of length 0.3 along l
    from the axis point nearest ``center``. Returns the scene."""
    seg = axis_segment(l, m, half_length, center)
    scene.line(name + "/line", seg, color=color)
    scene.vector(name + "/direction", 0.3 * np.asarray(l, float), origin=seg.mean(axis=0),
                 color=color, radius=0.012)
    return scene


def plot_screw_axis(ax, l, m, half_length=1.0, center=None, color=AXIS_COLOR, label="screw axis"):
    """Draw the screw axis (l, m) on matplotlib 3-d axes as a dash-dotted line."""
    seg = axis_segment(l, m, half_length, center)
    ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], "-.", color=color, lw=1.8, label=label)
    return ax
