"""Write the typical wrong submissions of exercises 14-33 into tests/submissions/class/.

    python -m tests.submissions.make_typical [--release DIR]

Each is the student notebook of an exercise with every answer cell filled: some with the
instructor's solution, the others with a mistake students make (a sign, a side, an order, degrees,
a dropped term, a formula that loses its digits near a singular point). expected.json gives the
honest score and the feedback of each. The notebooks are committed; this script says how they
were made, and remakes them after a change of the exercises.
"""

import argparse
import copy
import tempfile
from pathlib import Path

import nbformat

from tests.submissions.make_attacks import CLASS, build


def _one_wrong(exercise, k, source, answers=2):
    """A submission of ``exercise`` with answer cell ``k`` replaced by ``source`` and every
    other of its ``answers`` answer cells solved: one mistake, the rest right."""
    return exercise, dict(solved=tuple(i for i in range(answers) if i != k), wrong={k: source})


TYPICAL = {
    "inverse_translation": ("ex14_points_and_frames", dict(wrong={
        0: "def point_in_frame(T_wa, T_wb, p_b):\n"
           "    # the inverse of T_wa taken as [R^T, -p]\n"
           "    R, p = T_wa[:3, :3], T_wa[:3, 3]\n"
           "    return R.T @ (T_wb[:3, :3] @ p_b + T_wb[:3, 3]) - p",
        1: "def vector_in_frame(T_wa, T_wb, v_b):\n"
           "    # the direction moved like a point\n"
           "    p_w = T_wb[:3, :3] @ v_b + T_wb[:3, 3]\n"
           "    return T_wa[:3, :3].T @ (p_w - T_wa[:3, 3])"})),
    "euler_sequence": ("ex15_euler_angles", dict(wrong={
        0: "def zyx_to_matrix(angles):\n"
           "    yaw, pitch, roll = angles\n"
           "    return (so3.exp([roll, 0, 0]) @ so3.exp([0, pitch, 0])\n"
           "            @ so3.exp([0, 0, yaw]))",
        1: "def device_angles(R):\n"
           "    # read as yaw, pitch, roll (Z-Y'-X'')\n"
           "    return np.array([np.arctan2(R[1, 0], R[0, 0]), -np.arcsin(R[2, 0]),\n"
           "                     np.arctan2(R[2, 1], R[2, 2])])"})),
    "edge_case": ("ex16_quaternion_precision", dict(wrong={
        0: "def quat_from_matrix(R):\n"
           "    w = 0.5 * np.sqrt(1 + np.trace(R))\n"
           "    return np.array([w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w),\n"
           "                     (R[1, 0] - R[0, 1]) / (4 * w)])",
        1: "def quat_rotate(q, v):\n"
           "    conj = q * np.array([1.0, -1, -1, -1])\n"
           "    p = quaternion.multiply(quaternion.multiply(conj, np.concatenate([[0.0], v])), q)\n"
           "    return p[1:]"})),
    "left_right": ("ex17_so3_jacobians", dict(wrong={
        0: "def jac_right_inv(phi):\n"
           "    theta = np.linalg.norm(phi)\n"
           "    P = so3.hat(phi)\n"
           "    c = 1 / 12 if theta < 1e-4 else (\n"
           "        1 / theta**2 - (1 + np.cos(theta)) / (2 * theta * np.sin(theta)))\n"
           "    return np.eye(3) - 0.5 * P + c * P @ P",
        1: "def jac_right(phi):\n"
           "    theta = np.linalg.norm(phi)\n"
           "    P = so3.hat(phi)\n"
           "    return (np.eye(3) - (1 - np.cos(theta)) / theta**2 * P\n"
           "            + (theta - np.sin(theta)) / theta**3 * P @ P)"})),
    "degrees": _one_wrong("ex18_screw_axis", 0, (
        "def screw_of(T):\n"
        "    R, t = T[:3, :3], T[:3, 3]\n"
        "    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])\n"
        "    theta = np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))\n"
        "    u = w / np.linalg.norm(w)\n"
        "    d = u @ t\n"
        "    c = np.linalg.lstsq(np.vstack([np.eye(3) - R, u]), np.append(t - d * u, 0.0),\n"
        "                        rcond=None)[0]\n"
        "    return u, c, np.degrees(theta), d")),
    "decoupled": ("ex19_dual_quaternions", dict(wrong={
        0: "def dq_from_pose(T):\n"
           "    R = T[:3, :3]\n"
           "    w = 0.5 * np.sqrt(1 + np.trace(R))\n"
           "    qr = np.array([w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w),\n"
           "                   (R[1, 0] - R[0, 1]) / (4 * w)])\n"
           "    qd = 0.5 * quaternion.multiply(qr, np.concatenate([[0.0], T[:3, 3]]))\n"
           "    return np.concatenate([qr, qd])",
        1: "def sclerp(T0, T1, t):\n"
           "    R0, R1 = T0[:3, :3], T1[:3, :3]\n"
           "    R = R0 @ so3.exp(t * so3.log(R0.T @ R1))\n"
           "    return se3.from_rt(R, (1 - t) * T0[:3, 3] + t * T1[:3, 3])"})),
    "dropped_term": _one_wrong("ex20_rkmk4", 1, (
        "def rkmk4_step(W, t, R, h):\n"
        "    k1, k2 = omega(W, t), omega(W, t + h / 2)\n"
        "    k3, k4 = omega(W, t + h / 2), omega(W, t + h)\n"
        "    return R @ so3.exp(h / 6 * (k1 + 2 * k2 + 2 * k3 + k4))")),
    "to_left": _one_wrong("ex20_rkmk4", 0, (
        "def lie_euler_step(W, t, R, h):\n"
        "    return so3.exp(h * omega(W, t)) @ R")),
    "sign": _one_wrong("ex21_gauss_newton", 1, (
        "def gauss_newton_step(Rs, R):\n"
        "    r = [so3.log(Ri.T @ R) for Ri in Rs]\n"
        "    J = [so3.jac_right_inv(ri) for ri in r]\n"
        "    H = sum(Ji.T @ Ji for Ji in J)\n"
        "    g = sum(Ji.T @ ri for Ji, ri in zip(J, r))\n"
        "    return R @ so3.exp(np.linalg.solve(H, g))")),
    "mean_residual": _one_wrong("ex21_gauss_newton", 1, (
        "def gauss_newton_step(Rs, R):\n"
        "    r = np.mean([so3.log(Ri.T @ R) for Ri in Rs], axis=0)\n"
        "    return R @ so3.exp(-r)")),
    "reflection": ("ex22_registration", dict(wrong={
        0: "def register(A, B):\n"
           "    a, b = A - A.mean(0), B - B.mean(0)\n"
           "    U, _, Vt = np.linalg.svd(a.T @ b)\n"
           "    R = Vt.T @ U.T\n"
           "    return R, B.mean(0) - R @ A.mean(0)",
        1: "def tre_rms(A, target, sigma):\n"
           "    a = A - A.mean(0)\n"
           "    _, _, Vt = np.linalg.svd(a)\n"
           "    r = target - A.mean(0)\n"
           "    ratio = sum((r @ r - (r @ e)**2) / np.mean(np.sum(a**2, 1) - (a @ e)**2)\n"
           "                for e in Vt)\n"
           "    return np.sqrt(sigma**2 / len(A) * (1 + ratio / 3))"})),
    "no_reset": _one_wrong("ex23_ekf_update", 0, (
        "def ekf_update(R, P, g, y, sigma):\n"
        "    H = so3.hat(R.T @ g)\n"
        "    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + sigma**2 * np.eye(3))\n"
        "    delta = K @ (y - R.T @ g)\n"
        "    return R @ so3.exp(delta), (np.eye(3) - K @ H) @ P")),
    "transpose": ("ex24_frames_of_things", dict(wrong={
        0: "def covariance_in_frame(T_ab, S_b):\n"
           "    R = T_ab[:3, :3]\n"
           "    return R.T @ S_b @ R",
        1: "def plane_in_frame(T_ab, n_b, d_b):\n"
           "    return T_ab[:3, :3] @ n_b, d_b"})),
    "edge_case_angle": _one_wrong("ex25_axis_angle", 1, (
        "def angle_between(R1, R2):\n"
        "    return np.arccos(np.clip((np.trace(R1.T @ R2) - 1) / 2, -1, 1))")),
    "degrees_rodrigues": _one_wrong("ex25_axis_angle", 0, (
        "def rodrigues(u, theta):\n"
        "    th = np.radians(theta)\n"
        "    K = so3.hat(u)\n"
        "    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K")),
    "long_way": ("ex26_quaternion_slerp", dict(wrong={
        0: "def quat_compose(q_ab, q_bc):\n"
           "    w1, v1, w2, v2 = q_bc[0], q_bc[1:], q_ab[0], q_ab[1:]\n"
           "    q = np.concatenate([[w1 * w2 - v1 @ v2], w1 * v2 + w2 * v1 + np.cross(v1, v2)])\n"
           "    return q if q[0] >= 0 else -q",
        1: "def quat_slerp(q0, q1, t):\n"
           "    c = np.clip(q0 @ q1, -1.0, 1.0)\n"
           "    omega = np.arccos(c)\n"
           "    if omega < 1e-6:\n"
           "        q = (1 - t) * q0 + t * q1\n"
           "        q = q / np.linalg.norm(q)\n"
           "    else:\n"
           "        q = (np.sin((1 - t) * omega) * q0 + np.sin(t * omega) * q1) / np.sin(omega)\n"
           "    return q if q[0] >= 0 else -q"})),
    "left_side": ("ex27_so3_derivatives", dict(wrong={
        0: "def rotated_point_jacobian(R, p):\n"
           "    return -so3.hat(R @ p)",
        1: "def relative_rotation_jacobians(R1, R2):\n"
           "    Jinv = so3.jac_right_inv(so3.log(R1.T @ R2))\n"
           "    return -Jinv, Jinv"})),
    "rho_phi_order": ("ex28_se3_adjoint_exp", dict(wrong={
        0: "def se3_adjoint(T):\n"
           "    R, p = T[:3, :3], T[:3, 3]\n"
           "    return np.block([[R, np.zeros((3, 3))], [so3.hat(p) @ R, R]])",
        1: "def se3_exp(xi):\n"
           "    T = np.eye(4)\n"
           "    T[:3, :3], T[:3, 3] = so3.exp(xi[3:]), xi[:3]\n"
           "    return T"})),
    "sign_graph": ("ex29_pose_graph_step", dict(wrong={
        0: "def pose_graph_step(T01, T12, T02, X1, X2):\n"
           "    def err(T, Xi, Xj):\n"
           "        return se3.log(se3.inverse(T) @ se3.inverse(Xi) @ Xj)\n"
           "    I = np.eye(4)\n"
           "    e = [err(T01, I, X1), err(T12, X1, X2), err(T02, I, X2)]\n"
           "    D = se3.inverse(X1) @ X2\n"
           "    J = np.zeros((18, 12))\n"
           "    J[0:6, 0:6] = se3.jac_right_inv(e[0])\n"
           "    J[6:12, 0:6] = -se3.jac_right_inv(e[1]) @ se3.adjoint(se3.inverse(D))\n"
           "    J[6:12, 6:12] = se3.jac_right_inv(e[1])\n"
           "    J[12:18, 6:12] = se3.jac_right_inv(e[2])\n"
           "    d = np.linalg.solve(J.T @ J, J.T @ np.concatenate(e))\n"
           "    return X1 @ se3.exp(d[:6]), X2 @ se3.exp(d[6:])"})),
    "left_product": ("ex30_dual_quaternion_blending", dict(wrong={
        0: "def dq_to_pose(dq):\n"
           "    qr, qd = dq[:4], dq[4:]\n"
           "    t = 2 * quaternion.multiply(quaternion.conjugate(qr), qd)\n"
           "    T = np.eye(4)\n"
           "    T[:3, :3], T[:3, 3] = quaternion.to_matrix(qr), t[1:]\n"
           "    return T",
        1: "def dlb(dqs, weights):\n"
           "    total = weights @ dqs\n"
           "    qr, qd = total[:4], total[4:]\n"
           "    n = np.linalg.norm(qr)\n"
           "    qr, qd = qr / n, qd / n - qr * (qr @ qd) / n ** 3\n"
           "    T = np.eye(4)\n"
           "    T[:3, :3] = quaternion.to_matrix(qr)\n"
           "    T[:3, 3] = 2 * quaternion.multiply(qd, quaternion.conjugate(qr))[1:]\n"
           "    return T"})),
    "reversed_product": _one_wrong("ex31_heun_crouch_grossman", 1, (
        "def cg3_step(W, c, t, R, h):\n"
        "    F1 = omega(W, c, t, R)\n"
        "    F2 = omega(W, c, t + 3 / 4 * h, R @ so3.exp(3 / 4 * h * F1))\n"
        "    X3 = R @ so3.exp(119 / 216 * h * F1) @ so3.exp(17 / 108 * h * F2)\n"
        "    F3 = omega(W, c, t + 17 / 24 * h, X3)\n"
        "    return (R @ so3.exp(24 / 17 * h * F3) @ so3.exp(-2 / 3 * h * F2)\n"
        "            @ so3.exp(13 / 51 * h * F1))")),
    "stage_at_start": _one_wrong("ex31_heun_crouch_grossman", 0, (
        "def heun_step(W, c, t, R, h):\n"
        "    v1 = omega(W, c, t, R)\n"
        "    v2 = omega(W, c, t + h, R)\n"
        "    return R @ so3.exp(h / 2 * (v1 + v2))")),
    "no_reset_se3": ("ex32_position_fix_nees", dict(wrong={
        0: "def position_update(T, P, y, sigma):\n"
           "    H = np.hstack([T[:3, :3], np.zeros((3, 3))])\n"
           "    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + sigma**2 * np.eye(3))\n"
           "    delta = K @ (y - T[:3, 3])\n"
           "    return T @ se3.exp(delta), (np.eye(6) - K @ H) @ P",
        1: "def nees_band(dof, runs, level):\n"
           "    lo, hi = stats.chi2.ppf([(1 - level) / 2, (1 + level) / 2], dof)\n"
           "    return lo, hi"})),
    "phi_rho_order": ("ex33_registration_covariance_icp", dict(wrong={
        0: "def registration_covariance(A, fle_rms):\n"
           "    s2, a = fle_rms**2 / 3, A.mean(0)\n"
           "    x = A - a\n"
           "    Sp = s2 * np.linalg.inv(np.sum(x * x) * np.eye(3) - x.T @ x)\n"
           "    K = so3.hat(a)\n"
           "    # the rotation first\n"
           "    return np.block([[Sp, Sp @ K.T],\n"
           "                     [K @ Sp, s2 / len(A) * np.eye(3) + K @ Sp @ K.T]])",
        1: "def icp_step(source, target, R, t):\n"
           "    d = ((source[:, None] - target[None]) ** 2).sum(-1)\n"
           "    matched = target[d.argmin(1)]\n"
           "    a, b = source - source.mean(0), matched - matched.mean(0)\n"
           "    U, _, Vt = np.linalg.svd(a.T @ b)\n"
           "    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])\n"
           "    Rn = Vt.T @ D @ U.T\n"
           "    return Rn, matched.mean(0) - Rn @ source.mean(0)"})),
}


def main(argv=None):
    from tools import exercises

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--release", type=Path)
    p.add_argument("--out", type=Path, default=CLASS)
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        release = args.release or Path(tmp)
        if args.release is None:
            exercises.release(release, Path(tmp) / "pages", quiet=True)
        for name, (exercise, kw) in TYPICAL.items():
            nb = build(release, exercise, **copy.deepcopy(kw))
            (args.out / name).mkdir(parents=True, exist_ok=True)
            nbformat.write(nb, args.out / name / f"{exercise}.ipynb")
            print(f"wrote {name}/{exercise}.ipynb")


if __name__ == "__main__":
    main()
