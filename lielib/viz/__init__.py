"""Drawing frames, chains and uncertainty: matplotlib figures and meshcat 3-d scenes.

* :mod:`lielib.viz.geometry`: the numbers behind the pictures (confidence radii and
  ellipsoids, orthographic projections, frame segments), tested on their own;
* :mod:`lielib.viz.mpl`: matplotlib figures (``axes3d``, ``plot_frame``, ``plot_chain``,
  ``plot_ellipsoid``, ``plot_projections``, ``plot_banana``, ...);
* :mod:`lielib.viz.scene`: :class:`Scene`, a meshcat scene recorded without a server and shown
  in the HTML book (which ships the viewer once), in a running notebook, or as a file;
* :mod:`lielib.viz.sphinx`: the Sphinx extension that makes a book build use the shared viewer.

Frame axes are x red, y green, z blue; confidence regions use the chi-square radius of their
dimension at a stated level (95 % by default).
"""

from . import geometry, mpl, scene, style
from .geometry import (arc_points, chain_segments, confidence_radius, ellipse_points,
                       ellipsoid_axes, ellipsoid_points, frame_segments, inside, mahalanobis2,
                       plane_indices, project)
from .mpl import (apply_style, axes3d, plot_banana, plot_chain, plot_ellipse, plot_ellipsoid,
                  plot_frame, plot_points, plot_pose_samples, plot_projections,
                  plot_rotation_axis, plot_vector, set_equal_aspect)
from .scene import Scene
from .style import AXIS_COLORS, LEVEL

__all__ = [
    "geometry", "mpl", "scene", "style", "Scene", "AXIS_COLORS", "LEVEL",
    *geometry.__all__,
    "apply_style", "axes3d", "set_equal_aspect", "plot_frame", "plot_chain", "plot_points",
    "plot_vector", "plot_rotation_axis", "plot_ellipsoid", "plot_ellipse", "plot_projections",
    "plot_pose_samples", "plot_banana",
]
