"""The book's drawing style, shared by the matplotlib figures and the meshcat scenes.

Frame axes are x red, y green, z blue everywhere (matplotlib's tab10 shades, so that a figure and
a scene of the same frames look alike); uncertainty is drawn in one colour per role.
"""

#: Colours of the x, y and z axes of a frame.
AXIS_COLORS = ("#d62728", "#2ca02c", "#1f77b4")
#: Links of a kinematic chain.
LINK_COLOR = "#555555"
#: Confidence ellipsoids and ellipses.
ELLIPSOID_COLOR = "#9467bd"
#: Monte Carlo samples.
SAMPLE_COLOR = "#7f7f7f"
#: Vectors, rotation axes and paths.
VECTOR_COLOR = "#ff7f0e"
#: Default confidence level of every ellipsoid the book draws.
LEVEL = 0.95


def hex_to_int(color):
    """``'#rrggbb'`` -> ``0xrrggbb``, the integer form three.js (meshcat) takes."""
    if isinstance(color, int):
        return color
    text = str(color).lstrip("#")
    if len(text) != 6:
        raise ValueError(f"colour must be '#rrggbb' or an int, got {color!r}")
    return int(text, 16)


def hex_to_rgb(color):
    """``'#rrggbb'`` or ``0xrrggbb`` -> ``(r, g, b)`` in [0, 1]."""
    value = hex_to_int(color)
    return ((value >> 16) & 255) / 255.0, ((value >> 8) & 255) / 255.0, (value & 255) / 255.0
