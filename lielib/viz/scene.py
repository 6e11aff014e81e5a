"""meshcat 3-d scenes recorded without a server, for the book, a live notebook or a file.

A :class:`Scene` wraps a ``meshcat.Visualizer`` whose window records every command (meshcat's
own msgpack encoding) instead of sending it to a server. Showing the scene replays the
commands in meshcat's viewer inside an ``<iframe class="lielib-scene" srcdoc=...>``:

* in the HTML book (the environment variable ``LIELIB_SCENE_VIEWER`` is set, which the Sphinx
  extension :mod:`lielib.viz.sphinx` does for the kernels of a book build) the frame loads the
  one copy of the viewer the book ships, ``_static/meshcat/main.min.js``, relative to the
  embedding page's root (its ``data-content_root``); a scene then weighs a few kB;
* anywhere else (a running notebook) the viewer is inlined into the frame (about 0.9 MB), so
  that the scene works with no file and no server;
* :meth:`Scene.save` writes a standalone page (viewer inlined, or loaded from a given URL).

Poses are (4, 4) matrices ``[[R, t], [0, 1]]``; frame axes are x red, y green, z blue; lengths
are in the units of the poses (the default sizes suit a scene about a metre across).
"""

import base64
import html
import json
import os
import warnings
from pathlib import Path

import numpy as np

with warnings.catch_warnings():
    # meshcat imports its server module, and with it pyzmq's deprecated zmq.eventloop.ioloop.
    warnings.filterwarnings("ignore", message="zmq.eventloop.ioloop is deprecated",
                            category=DeprecationWarning)
    import meshcat
    import meshcat.geometry as g
    from meshcat.animation import Animation
    from meshcat.commands import SetAnimation
import umsgpack

from .. import _check, se3, so3
from . import geometry as geo
from .style import (AXIS_COLORS, ELLIPSOID_COLOR, LEVEL, LINK_COLOR, SAMPLE_COLOR,
                    VECTOR_COLOR, hex_to_int)

__all__ = ["Scene", "VIEWER_JS", "VIEWER_ENV", "BOOK_VIEWER"]

#: meshcat's viewer bundle (three.js included) in the installed, pinned meshcat package.
VIEWER_JS = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
#: Set in a book build: the viewer's path relative to the root of the HTML book.
VIEWER_ENV = "LIELIB_SCENE_VIEWER"
#: Where the book ships the viewer (``make assets`` copies it to ``book/_assets/meshcat/``).
BOOK_VIEWER = "_static/meshcat/main.min.js"

# three.js loop modes (THREE.LoopOnce, LoopRepeat, LoopPingPong).
_LOOPS = {"once": 2200, "repeat": 2201, "pingpong": 2202}

_PAGE = """<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>{title}</title>
<style>
html, body {{margin: 0; height: 100%; overflow: hidden; background: #fff;}}
#meshcat-pane {{width: 100vw; height: 100vh; overflow: hidden;}}
.lielib-missing {{font: 14px sans-serif; color: #a00; padding: 1em;}}
</style></head>
<body><div id="meshcat-pane"></div>
<script id="lielib-commands" type="application/json">{commands}</script>
<script id="lielib-target" type="application/json">{target}</script>
<script>
function lielibMissing(what) {{
  var p = document.createElement("p");
  p.className = "lielib-missing";
  p.textContent = "The 3-d viewer could not be loaded: " + what;
  document.body.insertBefore(p, document.body.firstChild);
  console.error("lielib scene: " + what);
}}
function lielibReplay() {{
  if (typeof MeshCat === "undefined") {{ lielibMissing("MeshCat is not defined"); return; }}
  var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
  var commands = JSON.parse(document.getElementById("lielib-commands").textContent);
  for (var k = 0; k < commands.length; k++) {{
    var bin = atob(commands[k]), bytes = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    viewer.handle_command_bytearray(bytes);
  }}
  var target = JSON.parse(document.getElementById("lielib-target").textContent);
  viewer.controls.target.set(target[0], target[1], target[2]);
  viewer.controls.update();
  // The animation's play, pause and time slider are in meshcat's control panel ("Open
  // Controls"); with the scene tree folded they are the first thing it shows.
  viewer.gui.__folders["Scene"].close();
  window.lielibViewer = viewer;
}}
</script>
{viewer}
</body></html>
"""

# Inside a srcdoc frame, relative URLs resolve against the embedding page; its root comes from
# the data-content_root attribute Sphinx puts on <html>.
_LOAD_FROM_BOOK = """<script>
(function () {{
  var root;
  try {{ root = window.parent.document.documentElement.dataset.content_root; }} catch (e) {{}}
  if (root === undefined) {{
    lielibMissing("this frame is not inside a page of the book");
    return;
  }}
  var s = document.createElement("script");
  s.src = root + "{path}";
  s.onload = lielibReplay;
  s.onerror = function () {{ lielibMissing(s.src + " is missing (run make assets)"); }};
  document.head.appendChild(s);
}})();
</script>"""


class _Recorder:
    """A meshcat "window" that keeps the packed commands instead of sending them to a server."""

    def __init__(self):
        self.commands = []

    def send(self, command):
        self.commands.append(_pack(command.lower()))


def _pack(data):
    # Single precision is plenty on screen and halves the size of transforms and keyframes.
    return umsgpack.packb(data, force_float_precision="single")


class _PointsMaterial(g.Material):
    """meshcat's PointsMaterial with one colour for all points (meshcat's own always reads
    per-vertex colours, which doubles the size of a one-colour cloud)."""

    def __init__(self, size, color):
        super().__init__()
        self.size, self.color = size, color

    def lower(self, object_data):
        return {"uuid": self.uuid, "type": "PointsMaterial", "color": self.color,
                "size": self.size, "vertexColors": False}


def _align_y(d):
    """Rotations that turn the y axis onto the directions ``d`` (..., 3), the shortest way.

    meshcat's cylinders stand along y; the shortest rotation varies smoothly along a path.
    """
    d = np.asarray(d, dtype=np.float64)
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    u = d / np.where(n > 0, n, 1.0)
    c = np.cross([0.0, 1.0, 0.0], u)
    s = np.linalg.norm(c, axis=-1, keepdims=True)
    angle = np.arctan2(s, u[..., 1:2])
    w = c * (angle / np.where(s > 1e-12, s, 1.0))
    # Antiparallel to y: half a turn about x.
    flip = (s[..., 0] <= 1e-12) & (u[..., 1] < 0)
    w = np.where(flip[..., None], [np.pi, 0.0, 0.0], w)
    return so3.exp(w)


def _link(p0, p1):
    """Pose of a unit cylinder's centre for a link from ``p0`` to ``p1``, and its length."""
    R = _align_y(p1 - p0)
    length = np.linalg.norm(p1 - p0, axis=-1)
    return se3.from_rt(R, 0.5 * (p0 + p1)), length


def _y_up(p):
    return [float(p[0]), float(p[2]), float(-p[1])]


def _link_in_frame(T):
    """The vector from each frame's origin to the next one's, in the first frame's axes:
    ``R_i^T (t_{i+1} - t_i)``. (..., n, 4, 4) -> (..., n - 1, 3)."""
    R, t = T[..., :-1, :3, :3], T[..., :3, 3]
    return np.einsum("...ji,...j->...i", R, t[..., 1:, :] - t[..., :-1, :])


def _scaled_y(T, length):
    S = np.array(T, dtype=np.float64, copy=True)
    S[..., :3, 1] *= np.asarray(length)[..., None]
    return S


class Scene:
    """A meshcat scene recorded in memory: frames, chains, ellipsoids, points, animations.

    ``height`` is the frame's height in pixels in a page; ``fps`` the frame rate of its
    animation; ``loop`` ``'repeat'``, ``'pingpong'`` or ``'once'``; ``grid`` ``(size, step)`` of
    the square grid drawn in the plane z = 0 around the origin (None for none); ``camera`` and
    ``target`` as in :meth:`camera`. ``scene.vis`` is the ``meshcat.Visualizer`` for anything
    drawn with meshcat's own geometry. Every drawing method takes a name (a path in the scene
    tree, e.g. ``"arm/elbow"``) and returns the scene, so a cell can end with one.
    """

    def __init__(self, height=420, fps=30, loop="repeat", title="3-d scene", grid=(2.0, 0.25),
                 camera=(2.2, -2.8, 1.9), target=(0.0, 0.0, 0.0)):
        if loop not in _LOOPS:
            raise ValueError(f"loop must be one of {sorted(_LOOPS)}, got {loop!r}")
        self._recorder = _Recorder()
        self.vis = meshcat.Visualizer(window=self._recorder)
        self.height, self.fps, self.loop, self.title = int(height), fps, loop, title
        self._animation = Animation(default_framerate=fps)
        self._frames = 0
        # A light background, so that the axes read as they do in the figures (the viewer
        # scales these colours by 255: RGB in [0, 1]).
        self.vis["/Background"].set_property("top_color", [0.98, 0.98, 0.98])
        self.vis["/Background"].set_property("bottom_color", [0.80, 0.83, 0.87])
        # meshcat's own axes helper would be mistaken for a frame of the scene.
        self.vis["/Axes"].set_property("visible", False)
        # meshcat's 20 m grid has lines that pass behind the camera, and software WebGL
        # (SwiftShader) drops such lines whole: a grid sized to the scene draws everywhere.
        self.vis["/Grid"].set_property("visible", False)
        if grid is not None:
            self._grid(*grid)
        self.camera(camera, target)

    def _grid(self, size, step):
        if not 0 < step <= size:
            raise ValueError(f"grid: need 0 < step <= size, got size {size}, step {step}")
        ticks = np.arange(-0.5 * size, 0.5 * size + 0.5 * step, step)
        a, b = np.broadcast_arrays(ticks[:, None], [-0.5 * size, 0.5 * size])
        zero = np.zeros_like(a)
        lines = np.concatenate([np.stack([a, b, zero], -1), np.stack([b, a, zero], -1)])
        geom = g.PointsGeometry(lines.reshape(-1, 3).T.astype(np.float32))
        mat = g.LineBasicMaterial(color=0x9aa3ad, opacity=0.7)
        self.vis["grid"].set_object(g.LineSegments(geom, mat))

    # -- recording -------------------------------------------------------------------------

    @property
    def commands(self):
        """The packed meshcat commands in replay order (the animation, if any, last)."""
        out = list(self._recorder.commands)
        if self._animation.clips:
            cmd = SetAnimation(self._animation, play=True).lower()
            cmd["options"]["loopMode"] = _LOOPS[self.loop]
            cmd["options"]["repetitions"] = 1 if self.loop == "once" else float("inf")
            out.append(_pack(cmd))
        return out

    def camera(self, position, target=(0.0, 0.0, 0.0), fov=40.0):
        """Put the camera at ``position`` looking at ``target`` (the centre it orbits about),
        with a vertical field of view of ``fov`` degrees (meshcat's 75 distorts the edges)."""
        position = _check.array(position, "position", (3,))
        target = _check.array(target, "target", (3,))
        if not np.linalg.norm(position - target) > 0:
            raise ValueError("camera: position and target must differ")
        cam = self.vis["/Cameras/default/rotated/<object>"]
        # The camera's parent undoes the viewer's turn to z-up: its coordinates are three.js's
        # y-up ones, (x, z, -y) of ours.
        cam.set_property("position", _y_up(position))
        cam.set_property("fov", float(fov))
        # meshcat has no command for the point the orbit controls look at; the page sets it.
        self._target = _y_up(target)
        return self

    # -- drawing ---------------------------------------------------------------------------

    def _arrow(self, path, direction, origin, color, radius, opacity=1.0):
        d = _check.array(direction, "direction", (3,))
        o = _check.array(origin, "origin", (3,))
        length = float(np.linalg.norm(d))
        if length == 0.0:
            raise ValueError(f"{path}: an arrow needs a non-zero direction")
        mat = g.MeshLambertMaterial(color=hex_to_int(color), opacity=opacity)
        R = _align_y(d)
        u = d / length
        head = min(0.25 * length, 6.0 * radius)
        self.vis[path + "/shaft"].set_object(g.Cylinder(length - head, radius), mat)
        self.vis[path + "/shaft"].set_transform(se3.from_rt(R, o + 0.5 * (length - head) * u))
        self.vis[path + "/head"].set_object(
            g.Cylinder(head, radiusTop=0.0, radiusBottom=2.2 * radius), mat)
        self.vis[path + "/head"].set_transform(se3.from_rt(R, o + (length - 0.5 * head) * u))

    def frame(self, name, T=None, scale=0.2, radius=None, opacity=1.0):
        """A frame's triad at pose ``T`` (default the identity): arrows of length ``scale``."""
        T = np.eye(4) if T is None else _check.pose(T, "T")
        radius = 0.04 * scale if radius is None else radius
        for k, axis in enumerate("xyz"):
            self._arrow(f"{name}/{axis}", scale * np.eye(3)[k], np.zeros(3), AXIS_COLORS[k],
                        radius, opacity)
        self.vis[name].set_transform(T)
        return self

    def vector(self, name, v, origin=(0.0, 0.0, 0.0), color=VECTOR_COLOR, radius=0.01):
        """An arrow from ``origin`` to ``origin + v``."""
        self._arrow(name, v, origin, color, radius)
        return self

    def chain(self, name, T, scale=0.15, link_radius=0.015, link_color=LINK_COLOR):
        """A kinematic chain: frames ``name/frame{i}`` at ``T[i]`` (n, 4, 4) and links
        (cylinders) between consecutive origins; link i is ``name/frame{i}/link``, attached to
        frame i, so that it moves with it."""
        geo.chain_segments(T)   # the shape check: at least two frames
        T = _check.pose(T, "T")
        for i, pose in enumerate(T):
            self.frame(f"{name}/frame{i}", pose, scale)
        mat = g.MeshLambertMaterial(color=hex_to_int(link_color))
        pose, length = _link(np.zeros(3), _link_in_frame(T))
        for i in range(len(T) - 1):
            self.vis[f"{name}/frame{i}/link"].set_object(g.Cylinder(1.0, link_radius), mat)
            self.vis[f"{name}/frame{i}/link"].set_transform(_scaled_y(pose[i], length[i]))
        return self

    def points(self, name, p, color=SAMPLE_COLOR, size=0.012):
        """A point cloud ``p`` (..., 3); ``color`` one colour or RGB rows in [0, 1], one a point."""
        p = _check.array(p, "p", (3,)).reshape(-1, 3)
        if isinstance(color, (str, int)):
            geom = g.PointsGeometry(p.T.astype(np.float32))
            self.vis[name].set_object(g.Points(geom, _PointsMaterial(size, hex_to_int(color))))
            return self
        rgb = _check.array(color, "color", (3,)).reshape(-1, 3)
        if len(rgb) != len(p):
            raise ValueError(f"color: {len(rgb)} colours for {len(p)} points")
        geom = g.PointsGeometry(p.T.astype(np.float32), color=rgb.T.astype(np.float32))
        self.vis[name].set_object(geom, g.PointsMaterial(size=size))
        return self

    def frame_cloud(self, name, T, scale=0.05, opacity=0.5):
        """The axes of many frames (n, 4, 4), e.g. Monte Carlo samples of a pose, as thin lines."""
        seg = geo.frame_segments(T, scale).reshape(-1, 3, 2, 3)
        for k, axis in enumerate("xyz"):
            geom = g.PointsGeometry(seg[:, k].reshape(-1, 3).T.astype(np.float32))
            mat = g.LineBasicMaterial(color=hex_to_int(AXIS_COLORS[k]), opacity=opacity)
            self.vis[f"{name}/{axis}"].set_object(g.LineSegments(geom, mat))
        return self

    def line(self, name, p, color=VECTOR_COLOR):
        """A polyline through the points ``p`` (n, 3), e.g. the path of a frame's origin."""
        p = _check.array(p, "p", (3,)).reshape(-1, 3)
        geom = g.PointsGeometry(p.T.astype(np.float32))
        self.vis[name].set_object(g.Line(geom, g.LineBasicMaterial(color=hex_to_int(color))))
        return self

    def ellipsoid(self, name, mean, cov, level=LEVEL, color=ELLIPSOID_COLOR, opacity=0.3,
                  wireframe=True):
        """The ``level`` confidence ellipsoid of ``N(mean, cov)`` in 3-d (chi-square radius,
        3 degrees of freedom): a translucent surface, and its wireframe if ``wireframe``."""
        mean = _check.array(mean, "mean", (3,))
        radii, axes = geo.ellipsoid_axes(cov, level)
        # A zero radius would give three.js a singular matrix (and NaN normals).
        radii = np.maximum(radii, 1e-9 * max(radii.max(), 1e-300))
        pose = se3.from_rt(axes, mean)
        surface = g.MeshLambertMaterial(color=hex_to_int(color), opacity=opacity,
                                        depthWrite=False)
        self.vis[name + "/surface"].set_object(g.Ellipsoid(radii), surface)
        self.vis[name + "/surface"].set_transform(pose)
        if wireframe:
            wire = g.MeshBasicMaterial(color=hex_to_int(color), wireframe=True, opacity=0.25,
                                       depthWrite=False)
            self.vis[name + "/wireframe"].set_object(g.Ellipsoid(radii), wire)
            self.vis[name + "/wireframe"].set_transform(pose)
        return self

    # -- animation -------------------------------------------------------------------------

    def _keyframes(self, n):
        if n < 2:
            raise ValueError(f"an animation needs at least two poses, got {n}")
        self._frames = max(self._frames, n)

    def animate_frame(self, name, T, scale=0.2, trace=True):
        """A frame moving through the poses ``T`` (n, 4, 4), one a video frame at ``fps``, e.g.
        ``se3.interpolate(T0, T1, s)``; with ``trace`` the path of its origin is drawn."""
        T = _check.pose(T, "T")
        if T.ndim != 3:
            raise ValueError(f"T must be a sequence of poses (n, 4, 4), got shape {T.shape}")
        self._keyframes(len(T))
        self.frame(name, T[0], scale)
        if trace:
            self.line(name + "_path", T[:, :3, 3])
        for i, pose in enumerate(T):
            with self._animation.at_frame(self.vis, i) as f:
                f[name].set_transform(pose)
        return self

    def animate_chain(self, name, T, scale=0.15, link_radius=0.015, link_color=LINK_COLOR):
        """A chain moving through configurations ``T`` (n_frames, n_links, 4, 4), e.g. the
        forward kinematics of a joint sweeping its range; frames and links follow.

        Only what moves gets keyframes: a frame whose pose is constant has none, and a link that
        is rigid in its frame (a revolute or fixed joint at the far end) just rides along.
        """
        T = _check.pose(T, "T")
        if T.ndim != 4:
            raise ValueError(f"T must have shape (n_frames, n_links, 4, 4), got {T.shape}")
        self._keyframes(len(T))
        self.chain(name, T[0], scale, link_radius, link_color)
        d = _link_in_frame(T)                                   # (n_frames, n_links - 1, 3)
        links, lengths = _link(np.zeros(3), d)
        tol = 1e-9 * max(1.0, float(np.abs(T[..., :3, 3]).max()))
        moving = [k for k in range(T.shape[1]) if np.ptp(T[:, k], axis=0).max() > tol]
        stretching = [k for k in range(d.shape[1]) if np.ptp(d[:, k], axis=0).max() > tol]
        for i in range(len(T)):
            with self._animation.at_frame(self.vis, i) as f:
                for k in moving:
                    f[f"{name}/frame{k}"].set_transform(T[i, k])
                for k in stretching:
                    f[f"{name}/frame{k}/link"].set_transform(links[i, k])
                    f[f"{name}/frame{k}/link"].set_property(
                        "scale", "vector3", [1.0, float(lengths[i, k]), 1.0])
        return self

    # -- output ----------------------------------------------------------------------------

    def html(self, viewer=None):
        """The scene as an HTML page: the viewer inlined (``viewer=None``, standalone) or loaded
        with ``<script src=viewer>`` (a URL relative to the page, or absolute)."""
        if viewer is None:
            tag = "<script>" + VIEWER_JS.read_text(encoding="utf-8") + "</script>"
        else:
            tag = f'<script src="{html.escape(str(viewer))}"></script>'
        return self._page(tag + "\n<script>lielibReplay();</script>")

    def _page(self, viewer_tag):
        commands = json.dumps([base64.b64encode(c).decode("ascii") for c in self.commands])
        return _PAGE.format(title=html.escape(self.title), commands=commands, viewer=viewer_tag,
                            target=json.dumps(self._target))

    def save(self, path, viewer=None):
        """Write the scene as an HTML page (standalone unless ``viewer`` is given); -> path."""
        path = Path(path)
        path.write_text(self.html(viewer), encoding="utf-8")
        return path

    def iframe(self, book_viewer=None):
        """The ``<iframe class="lielib-scene">`` that shows the scene in a page.

        With ``book_viewer`` (the viewer's path from the root of the HTML book) the frame loads
        the book's copy of the viewer; without it the viewer is inlined.
        """
        if book_viewer is None:
            page = self.html()
        else:
            page = self._page(_LOAD_FROM_BOOK.format(path=html.escape(book_viewer)))
        # What an attribute value in double quotes needs escaped (as meshcat's own srcdoc).
        srcdoc = page.replace("&", "&amp;").replace('"', "&quot;")
        return (f'<iframe class="lielib-scene" title="{html.escape(self.title)}" '
                f'style="width: 100%; height: {self.height}px; border: 1px solid #ccc; '
                f'border-radius: 4px;" srcdoc="{srcdoc}"></iframe>')

    def _repr_html_(self):
        return self.iframe(os.environ.get(VIEWER_ENV) or None)

    def show(self):
        """Display the scene now (in a notebook cell that does not end with it)."""
        from IPython.display import HTML, display

        display(HTML(self._repr_html_()))

    def __repr__(self):
        return (f"<lielib.viz.Scene {self.title!r}: {len(self.commands)} commands, "
                f"{self._frames} animation frames>")
