"""lielib: the small library behind the book *Rigid-body kinematics under uncertainty*.

Conventions (the book's conventions page states each with its reason):

* quaternions are Hamilton, scalar first ``(w, x, y, z)``;
* SE(3) tangent vectors are ``xi = (rho, phi)``, translation first;
* perturbations are right (local) by default, ``X (+) tau = X Exp(tau)``; left ones carry ``_left``;
* leading dimensions broadcast, trailing dimensions are the object; float64 throughout.
"""

__version__ = "0.1.0"
