"""sympy counterparts of lielib and the checks the book's chapters run on their formulas.

* :mod:`.so3`, :mod:`.se3`, :mod:`.quaternion`, :mod:`.dual`, :mod:`.dualquat`: the same
  conventions and names as the numeric modules, as exact sympy expressions;
* :mod:`.check`: :func:`~.check.formula`, the checks (:func:`~.check.identity`,
  :func:`~.check.first_order`, :func:`~.check.series`, :func:`~.check.agree`,
  :func:`~.check.jacobian`, :func:`~.check.covariance`) and the errata helpers;
* :mod:`.cases`: random and near-singular inputs for the numeric checks;
* :mod:`.zero`: the exact zero test behind the symbolic checks;
* :mod:`.display`: the helpers chapters display formulas with (:func:`~.display.show`).

Typical use in a chapter::

    import sympy as sp
    from lielib import so3
    from lielib.symbolic import check, cases, so3 as S, vector, scalar
    n, theta = vector("n"), scalar("theta")
    rod = check.formula("so3.rodrigues", "Rodrigues' formula", "taylor2023cartesian", "slide 35")
    check.identity(rod, S.exp_axis_angle(n, theta), S.rodrigues(n, theta), assume=[check.unit(n)])
    check.agree(rod, S.rodrigues(n, theta), [n, theta], so3.from_axis_angle, cases.axis_angle_cases())
"""

from . import cases, check, display, dual, dualquat, quaternion, se3, so3, zero
from .base import as_square, as_vector, inverse, matrix, norm, scalar, vector

__all__ = ["cases", "check", "display", "dual", "dualquat", "quaternion", "se3", "so3", "zero",
           "as_square", "as_vector", "inverse", "matrix", "norm", "scalar", "vector"]
