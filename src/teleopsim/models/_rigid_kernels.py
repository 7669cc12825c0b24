"""Compiled rigid-body dynamics of an n-joint serial arm (Featherstone's algorithms, world frame).

Every function is a Numba ``njit`` kernel over plain arrays that writes into caller-owned
buffers and allocates nothing, so that the simulation loop can call it at every stage. As in
:mod:`teleopsim.models._kernels`, they are compiled without Numba's reference counting
(``_nrt=False``).

The arm is described by four arrays, produced by :class:`teleopsim.models.rigid_body.RigidBodyArm`:

``ji`` : int64, shape (n, 2)
    Per joint: the parent joint's index (``-1`` for the base) and the joint type
    (:data:`REVOLUTE` or :data:`PRISMATIC`). Parents precede their children.
``jf`` : float64, shape (n, 15)
    Per joint: the fixed placement of the joint frame in its parent's frame, rotation
    (row-major, columns ``0:9``) and translation (m, ``9:12``), then the unit joint axis in the
    joint frame (``12:15``). The joint frame after the motion is
    ``placement * Rot(axis, q)`` (revolute, ``q`` in rad) or ``placement * Trans(axis q)``
    (prismatic, ``q`` in m), Pinocchio's convention.
``inert`` : float64, shape (n, 10)
    Per link (the body moved by that joint): mass (kg), centre of mass in the joint frame
    (m, ``1:4``), rotational inertia about the centre of mass in the joint frame
    (kg m^2, ``Ixx, Iyy, Izz, Ixy, Ixz, Iyz`` in ``4:10``). :func:`link_inertials` derives it from
    the nominal one with mass and inertia scaling and a payload.
``grav`` : float64, shape (3,)
    Gravitational acceleration in the base frame (m/s^2), e.g. ``(0, 0, -9.81)``.

Workspaces: ``ws`` float64 (n, :data:`NW`) and ``wm`` float64 (n, 2, 6, 6), see
:func:`workspaces`. Spatial vectors are 6-vectors ``(angular; linear)`` in the base frame, with
the linear part taken at the base origin (Plücker coordinates of the world frame, as in
Pinocchio's world-frame algorithms); working in one frame removes every change of coordinates
between links, so the backward passes are plain sums.

References
----------
R. Featherstone, *Rigid Body Dynamics Algorithms* (RBDA), Springer 2008: RNEA (Table 5.1),
CRBA (Table 6.2), ABA (Table 7.1), the spatial cross products (Sec. 2.9) and the derivative of
a moving spatial quantity (Sec. 2.11). The Coriolis matrix is the Christoffel one, computed
from the closed-form partial derivatives of the world-frame CRBA (see :func:`coriolis`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Joint types in ``ji[:, 1]``.
REVOLUTE = 0
PRISMATIC = 1

# Columns of the per-link workspace ``ws``.
_R = 0  # 0:9  rotation of the joint frame in the base frame (row-major)
_P = 9  # 9:12 origin of the joint frame in the base frame
_S = 12  # 12:18 joint motion subspace (axis), spatial, world frame
_V = 18  # 18:24 spatial velocity
_A = 24  # 24:30 spatial acceleration
_F = 30  # 30:36 spatial force (RNEA) / bias force pA (ABA)
_C = 36  # 36:42 velocity-product acceleration v x S qd
_U = 42  # 42:48 U = IA S (ABA) / F = Ic S (CRBA)
_D = 48  # D = S' U
_UU = 49  # u = tau - S' pA
_CW = 50  # 50:53 centre of mass in the base frame
_T = 53  # 53:59 scratch 6-vector
_T2 = 59  # 59:65 scratch 6-vector
_IC = 65  # 65:75 composite inertia (m, m c, I about the origin: xx yy zz xy xz yz)
_IA = 75  # 75:96 articulated inertia, upper triangle of the 6x6 row by row
_SC = 96  # 96:98 sin q, cos q
#: Number of columns of ``ws``.
NW = 98

#: Floating-point flags of the hot kernels: FMA contraction only. Reassociation (with ``nsz``
#: and ``arcp``) was measured no faster on top of it and made a kernel's last bit depend on
#: where it is inlined (``rnea`` differed from ``kinematics`` + ``rnea_after_kinematics`` by
#: an ulp); no ``nnan``/``ninf`` either, so that a diverging state still shows as non-finite.
_FASTMATH = {"contract"}


def workspaces(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Allocate the workspaces ``(ws, wm)`` for an ``n``-joint arm (done once, outside loops)."""
    return np.zeros((n, NW)), np.zeros((n, 2, 6, 6))


# --------------------------------------------------------------------------- spatial algebra
@njit(cache=True, _nrt=False, inline="always")
def _mcross(v: np.ndarray, m: np.ndarray, out: np.ndarray) -> None:
    """Motion cross product ``out = v x m`` (RBDA Eq. 2.31)."""
    wx, wy, wz, ux, uy, uz = v[0], v[1], v[2], v[3], v[4], v[5]
    ax, ay, az, bx, by, bz = m[0], m[1], m[2], m[3], m[4], m[5]
    out[0] = wy * az - wz * ay
    out[1] = wz * ax - wx * az
    out[2] = wx * ay - wy * ax
    out[3] = wy * bz - wz * by + uy * az - uz * ay
    out[4] = wz * bx - wx * bz + uz * ax - ux * az
    out[5] = wx * by - wy * bx + ux * ay - uy * ax


@njit(cache=True, _nrt=False, inline="always")
def _matvec6(A: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """``out = A x`` for a 6x6 ``A``."""
    for r in range(6):
        s = 0.0
        for c in range(6):
            s += A[r, c] * x[c]
        out[r] = s


@njit(cache=True, _nrt=False, inline="always")
def _dot6(a: np.ndarray, b: np.ndarray) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4] + a[5] * b[5]


# --------------------------------------------------------------------------- kinematics
@njit(cache=True, _nrt=False)
def kinematics(ji: np.ndarray, jf: np.ndarray, q: np.ndarray, ws: np.ndarray) -> None:
    """Pose of every joint frame and the joint axes in the base frame.

    Writes, per joint ``i``, the rotation ``ws[i, 0:9]`` (row-major), the origin
    ``ws[i, 9:12]`` (m) and the spatial axis ``S_i = ws[i, 12:18]`` (for a revolute joint
    ``(a, p x a)``, for a prismatic one ``(0, a)``, ``a`` the unit axis in the base frame).
    ``sin q_i``, ``cos q_i`` go to ``ws[i, 96:98]`` first; a loop that already has them (for
    instance rotated from the last node's, as the two-link path does) writes them there and
    calls :func:`kinematics_from_trig` instead.
    """
    n = ji.shape[0]
    for i in range(n):
        ws[i, _SC] = np.sin(q[i])
        ws[i, _SC + 1] = np.cos(q[i])
    kinematics_from_trig(ji, jf, q, ws)


@njit(cache=True, _nrt=False, fastmath=_FASTMATH)
def kinematics_from_trig(ji: np.ndarray, jf: np.ndarray, q: np.ndarray, ws: np.ndarray) -> None:
    """:func:`kinematics` with ``sin q_i``, ``cos q_i`` already in ``ws[i, 96:98]``.

    ``q`` is read only for prismatic joints.
    """
    n = ji.shape[0]
    for i in range(n):
        par = ji[i, 0]
        ax, ay, az = jf[i, 12], jf[i, 13], jf[i, 14]
        # local rotation L = Rplace Rot(a, q), local translation t
        if ji[i, 1] == REVOLUTE:
            s = ws[i, _SC]
            c = ws[i, _SC + 1]
            p00, p01, p02 = jf[i, 0], jf[i, 1], jf[i, 2]
            p10, p11, p12 = jf[i, 3], jf[i, 4], jf[i, 5]
            p20, p21, p22 = jf[i, 6], jf[i, 7], jf[i, 8]
            if ax == 0.0 and ay == 0.0:  # about +-z: two columns of Rplace turn
                s = s * az
                l00, l10, l20 = c * p00 + s * p01, c * p10 + s * p11, c * p20 + s * p21
                l01, l11, l21 = c * p01 - s * p00, c * p11 - s * p10, c * p21 - s * p20
                l02, l12, l22 = p02, p12, p22
            elif ax == 0.0 and az == 0.0:  # about +-y
                s = s * ay
                l00, l10, l20 = c * p00 - s * p02, c * p10 - s * p12, c * p20 - s * p22
                l02, l12, l22 = c * p02 + s * p00, c * p12 + s * p10, c * p22 + s * p20
                l01, l11, l21 = p01, p11, p21
            elif ay == 0.0 and az == 0.0:  # about +-x
                s = s * ax
                l01, l11, l21 = c * p01 + s * p02, c * p11 + s * p12, c * p21 + s * p22
                l02, l12, l22 = c * p02 - s * p01, c * p12 - s * p11, c * p22 - s * p21
                l00, l10, l20 = p00, p10, p20
            else:  # Rodrigues: Rot(a, q) = 1 + s [a]x + (1 - c) [a]x^2
                v = 1.0 - c
                r00 = c + v * ax * ax
                r01 = v * ax * ay - s * az
                r02 = v * ax * az + s * ay
                r10 = v * ax * ay + s * az
                r11 = c + v * ay * ay
                r12 = v * ay * az - s * ax
                r20 = v * ax * az - s * ay
                r21 = v * ay * az + s * ax
                r22 = c + v * az * az
                l00 = p00 * r00 + p01 * r10 + p02 * r20
                l01 = p00 * r01 + p01 * r11 + p02 * r21
                l02 = p00 * r02 + p01 * r12 + p02 * r22
                l10 = p10 * r00 + p11 * r10 + p12 * r20
                l11 = p10 * r01 + p11 * r11 + p12 * r21
                l12 = p10 * r02 + p11 * r12 + p12 * r22
                l20 = p20 * r00 + p21 * r10 + p22 * r20
                l21 = p20 * r01 + p21 * r11 + p22 * r21
                l22 = p20 * r02 + p21 * r12 + p22 * r22
            tx, ty, tz = jf[i, 9], jf[i, 10], jf[i, 11]
        else:
            l00, l01, l02 = jf[i, 0], jf[i, 1], jf[i, 2]
            l10, l11, l12 = jf[i, 3], jf[i, 4], jf[i, 5]
            l20, l21, l22 = jf[i, 6], jf[i, 7], jf[i, 8]
            d = q[i]
            tx = jf[i, 9] + d * (l00 * ax + l01 * ay + l02 * az)
            ty = jf[i, 10] + d * (l10 * ax + l11 * ay + l12 * az)
            tz = jf[i, 11] + d * (l20 * ax + l21 * ay + l22 * az)
        if par < 0:
            ws[i, 0], ws[i, 1], ws[i, 2] = l00, l01, l02
            ws[i, 3], ws[i, 4], ws[i, 5] = l10, l11, l12
            ws[i, 6], ws[i, 7], ws[i, 8] = l20, l21, l22
            ws[i, 9], ws[i, 10], ws[i, 11] = tx, ty, tz
        else:
            for r in range(3):
                p0 = ws[par, 3 * r]
                p1 = ws[par, 3 * r + 1]
                p2 = ws[par, 3 * r + 2]
                ws[i, 3 * r] = p0 * l00 + p1 * l10 + p2 * l20
                ws[i, 3 * r + 1] = p0 * l01 + p1 * l11 + p2 * l21
                ws[i, 3 * r + 2] = p0 * l02 + p1 * l12 + p2 * l22
                ws[i, 9 + r] = ws[par, 9 + r] + p0 * tx + p1 * ty + p2 * tz
        # axis in the base frame
        wx = ws[i, 0] * ax + ws[i, 1] * ay + ws[i, 2] * az
        wy = ws[i, 3] * ax + ws[i, 4] * ay + ws[i, 5] * az
        wz = ws[i, 6] * ax + ws[i, 7] * ay + ws[i, 8] * az
        if ji[i, 1] == REVOLUTE:
            px, py, pz = ws[i, 9], ws[i, 10], ws[i, 11]
            ws[i, _S], ws[i, _S + 1], ws[i, _S + 2] = wx, wy, wz
            ws[i, _S + 3] = py * wz - pz * wy
            ws[i, _S + 4] = pz * wx - px * wz
            ws[i, _S + 5] = px * wy - py * wx
        else:
            ws[i, _S], ws[i, _S + 1], ws[i, _S + 2] = 0.0, 0.0, 0.0
            ws[i, _S + 3], ws[i, _S + 4], ws[i, _S + 5] = wx, wy, wz


@njit(cache=True, _nrt=False)
def frame_pose(ws: np.ndarray, i: int, placement: np.ndarray, R: np.ndarray, p: np.ndarray) -> None:
    """Pose in the base frame of a frame fixed to link ``i`` (after :func:`kinematics`).

    ``placement`` (12,) is the frame's rotation (row-major) and origin in joint ``i``'s frame;
    ``R`` (3, 3) and ``p`` (3,) receive its rotation and origin (m) in the base frame.
    """
    for r in range(3):
        p0, p1, p2 = ws[i, 3 * r], ws[i, 3 * r + 1], ws[i, 3 * r + 2]
        for c in range(3):
            R[r, c] = p0 * placement[c] + p1 * placement[3 + c] + p2 * placement[6 + c]
        p[r] = ws[i, 9 + r] + p0 * placement[9] + p1 * placement[10] + p2 * placement[11]


@njit(cache=True, _nrt=False)
def _body_inertias(inert: np.ndarray, ws: np.ndarray, wm: np.ndarray) -> None:
    """Spatial inertia of every link in the base frame, ``wm[i, 0]`` (6, 6), RBDA Eq. 2.63.

    With ``c`` the centre of mass and ``Ic`` the rotational inertia about it, both in the base
    frame: ``[[Ic + m [c]x [c]x', m [c]x], [m [c]x', m 1]]``. Also the centre of mass,
    ``ws[i, 50:53]``.
    """
    n = inert.shape[0]
    for i in range(n):
        m, cx, cy, cz, w00, w01, w02, w11, w12, w22 = _link_com_inertia(inert, ws, i)
        ws[i, _CW], ws[i, _CW + 1], ws[i, _CW + 2] = cx, cy, cz
        I = wm[i, 0]
        mx, my, mz = m * cx, m * cy, m * cz
        # top-left: Ic + m (|c|^2 1 - c c')
        I[0, 0] = w00 + my * cy + mz * cz
        I[1, 1] = w11 + mx * cx + mz * cz
        I[2, 2] = w22 + mx * cx + my * cy
        I[0, 1] = I[1, 0] = w01 - mx * cy
        I[0, 2] = I[2, 0] = w02 - mx * cz
        I[1, 2] = I[2, 1] = w12 - my * cz
        # top-right m [c]x, bottom-left its transpose
        I[0, 3], I[0, 4], I[0, 5] = 0.0, -mz, my
        I[1, 3], I[1, 4], I[1, 5] = mz, 0.0, -mx
        I[2, 3], I[2, 4], I[2, 5] = -my, mx, 0.0
        I[3, 0], I[4, 0], I[5, 0] = 0.0, -mz, my
        I[3, 1], I[4, 1], I[5, 1] = mz, 0.0, -mx
        I[3, 2], I[4, 2], I[5, 2] = -my, mx, 0.0
        I[3, 3], I[4, 4], I[5, 5] = m, m, m
        I[3, 4] = I[3, 5] = I[4, 3] = I[4, 5] = I[5, 3] = I[5, 4] = 0.0


# --------------------------------------------------------------------------- dynamics
@njit(cache=True, _nrt=False, inline="always")
def _link_com_inertia(
    inert: np.ndarray, ws: np.ndarray, i: int
) -> tuple[float, float, float, float, float, float, float, float, float, float]:
    """``(m, cx, cy, cz, I00, I01, I02, I11, I12, I22)`` of link ``i`` in the base frame.

    The centre of mass ``c`` and the rotational inertia about it, ``R Ic R'``, after
    :func:`kinematics`.
    """
    m = inert[i, 0]
    r00, r01, r02 = ws[i, 0], ws[i, 1], ws[i, 2]
    r10, r11, r12 = ws[i, 3], ws[i, 4], ws[i, 5]
    r20, r21, r22 = ws[i, 6], ws[i, 7], ws[i, 8]
    lx, ly, lz = inert[i, 1], inert[i, 2], inert[i, 3]
    cx = ws[i, 9] + r00 * lx + r01 * ly + r02 * lz
    cy = ws[i, 10] + r10 * lx + r11 * ly + r12 * lz
    cz = ws[i, 11] + r20 * lx + r21 * ly + r22 * lz
    i00, i11, i22 = inert[i, 4], inert[i, 5], inert[i, 6]
    i01, i02, i12 = inert[i, 7], inert[i, 8], inert[i, 9]
    b00 = r00 * i00 + r01 * i01 + r02 * i02
    b01 = r00 * i01 + r01 * i11 + r02 * i12
    b02 = r00 * i02 + r01 * i12 + r02 * i22
    b10 = r10 * i00 + r11 * i01 + r12 * i02
    b11 = r10 * i01 + r11 * i11 + r12 * i12
    b12 = r10 * i02 + r11 * i12 + r12 * i22
    b20 = r20 * i00 + r21 * i01 + r22 * i02
    b21 = r20 * i01 + r21 * i11 + r22 * i12
    b22 = r20 * i02 + r21 * i12 + r22 * i22
    w00 = b00 * r00 + b01 * r01 + b02 * r02
    w01 = b00 * r10 + b01 * r11 + b02 * r12
    w02 = b00 * r20 + b01 * r21 + b02 * r22
    w11 = b10 * r10 + b11 * r11 + b12 * r12
    w12 = b10 * r20 + b11 * r21 + b12 * r22
    w22 = b20 * r20 + b21 * r21 + b22 * r22
    return m, cx, cy, cz, w00, w01, w02, w11, w12, w22


@njit(cache=True, _nrt=False, inline="always")
def _inertia_times(
    m: float,
    cx: float,
    cy: float,
    cz: float,
    w00: float,
    w01: float,
    w02: float,
    w11: float,
    w12: float,
    w22: float,
    xx: float,
    xy: float,
    xz: float,
    ox: float,
    oy: float,
    oz: float,
) -> tuple[float, float, float, float, float, float]:
    """A link's spatial inertia times the motion ``(x; o)``, from its structure (RBDA 2.63).

    ``h = m (o + x times c)`` and ``(Ic x + c times h; h)``: 30 flops instead of 72.
    """
    hx = m * (ox + xy * cz - xz * cy)
    hy = m * (oy + xz * cx - xx * cz)
    hz = m * (oz + xx * cy - xy * cx)
    nx = w00 * xx + w01 * xy + w02 * xz + cy * hz - cz * hy
    ny = w01 * xx + w11 * xy + w12 * xz + cz * hx - cx * hz
    nz = w02 * xx + w12 * xy + w22 * xz + cx * hy - cy * hx
    return nx, ny, nz, hx, hy, hz


@njit(cache=True, _nrt=False)
def rnea(
    ji: np.ndarray,
    jf: np.ndarray,
    inert: np.ndarray,
    grav: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    ddq: np.ndarray,
    tau: np.ndarray,
    ws: np.ndarray,
    wm: np.ndarray,
) -> None:
    """Inverse dynamics ``tau = M(q) ddq + C(q, dq) dq + G(q)`` (RNEA, RBDA Table 5.1).

    Gravity enters as the base's acceleration ``-grav``. With ``ddq = 0`` this gives the
    nonlinear effects ``C dq + G``; ``tau`` (N m or N) has shape (n,). ``tau`` may be ``ddq``
    itself (every ``ddq[i]`` is read before any ``tau[i]`` is written). ``wm`` is unused (kept
    so that every dynamics kernel takes the same workspaces).
    """
    kinematics(ji, jf, q, ws)
    rnea_after_kinematics(ji, inert, grav, dq, ddq, tau, ws)


@njit(cache=True, _nrt=False, fastmath=_FASTMATH)
def rnea_after_kinematics(
    ji: np.ndarray,
    inert: np.ndarray,
    grav: np.ndarray,
    dq: np.ndarray,
    ddq: np.ndarray,
    tau: np.ndarray,
    ws: np.ndarray,
) -> None:
    """:func:`rnea` on the kinematics already in ``ws`` (:func:`kinematics` at the same ``q``).

    Lets the loop share one forward kinematics between the plant and the controller's nominal
    model. Written out in scalars, with the link inertias applied from their structure.
    """
    n = ji.shape[0]
    for i in range(n):
        par = ji[i, 0]
        qd = dq[i]
        qdd = ddq[i]
        s0, s1, s2 = ws[i, _S], ws[i, _S + 1], ws[i, _S + 2]
        s3, s4, s5 = ws[i, _S + 3], ws[i, _S + 4], ws[i, _S + 5]
        if par < 0:
            wx, wy, wz, ux, uy, uz = s0 * qd, s1 * qd, s2 * qd, s3 * qd, s4 * qd, s5 * qd
            a0, a1, a2 = s0 * qdd, s1 * qdd, s2 * qdd
            a3 = s3 * qdd - grav[0]
            a4 = s4 * qdd - grav[1]
            a5 = s5 * qdd - grav[2]
        else:
            wx = ws[par, _V] + s0 * qd
            wy = ws[par, _V + 1] + s1 * qd
            wz = ws[par, _V + 2] + s2 * qd
            ux = ws[par, _V + 3] + s3 * qd
            uy = ws[par, _V + 4] + s4 * qd
            uz = ws[par, _V + 5] + s5 * qd
            a0 = ws[par, _A] + s0 * qdd
            a1 = ws[par, _A + 1] + s1 * qdd
            a2 = ws[par, _A + 2] + s2 * qdd
            a3 = ws[par, _A + 3] + s3 * qdd
            a4 = ws[par, _A + 4] + s4 * qdd
            a5 = ws[par, _A + 5] + s5 * qdd
        # velocity product (v x S) qd
        a0 += (wy * s2 - wz * s1) * qd
        a1 += (wz * s0 - wx * s2) * qd
        a2 += (wx * s1 - wy * s0) * qd
        a3 += (wy * s5 - wz * s4 + uy * s2 - uz * s1) * qd
        a4 += (wz * s3 - wx * s5 + uz * s0 - ux * s2) * qd
        a5 += (wx * s4 - wy * s3 + ux * s1 - uy * s0) * qd
        ws[i, _V], ws[i, _V + 1], ws[i, _V + 2] = wx, wy, wz
        ws[i, _V + 3], ws[i, _V + 4], ws[i, _V + 5] = ux, uy, uz
        ws[i, _A], ws[i, _A + 1], ws[i, _A + 2] = a0, a1, a2
        ws[i, _A + 3], ws[i, _A + 4], ws[i, _A + 5] = a3, a4, a5
        m, cx, cy, cz, w00, w01, w02, w11, w12, w22 = _link_com_inertia(inert, ws, i)
        f0, f1, f2, f3, f4, f5 = _inertia_times(
            m, cx, cy, cz, w00, w01, w02, w11, w12, w22, a0, a1, a2, a3, a4, a5
        )
        nx, ny, nz, hx, hy, hz = _inertia_times(
            m, cx, cy, cz, w00, w01, w02, w11, w12, w22, wx, wy, wz, ux, uy, uz
        )
        # f = I a + v x* (I v)
        ws[i, _F] = f0 + wy * nz - wz * ny + uy * hz - uz * hy
        ws[i, _F + 1] = f1 + wz * nx - wx * nz + uz * hx - ux * hz
        ws[i, _F + 2] = f2 + wx * ny - wy * nx + ux * hy - uy * hx
        ws[i, _F + 3] = f3 + wy * hz - wz * hy
        ws[i, _F + 4] = f4 + wz * hx - wx * hz
        ws[i, _F + 5] = f5 + wx * hy - wy * hx
    for i in range(n - 1, -1, -1):
        f0, f1, f2 = ws[i, _F], ws[i, _F + 1], ws[i, _F + 2]
        f3, f4, f5 = ws[i, _F + 3], ws[i, _F + 4], ws[i, _F + 5]
        tau[i] = (
            ws[i, _S] * f0
            + ws[i, _S + 1] * f1
            + ws[i, _S + 2] * f2
            + ws[i, _S + 3] * f3
            + ws[i, _S + 4] * f4
            + ws[i, _S + 5] * f5
        )
        par = ji[i, 0]
        if par >= 0:
            ws[par, _F] += f0
            ws[par, _F + 1] += f1
            ws[par, _F + 2] += f2
            ws[par, _F + 3] += f3
            ws[par, _F + 4] += f4
            ws[par, _F + 5] += f5


@njit(cache=True, _nrt=False)
def gravity(
    ji: np.ndarray,
    jf: np.ndarray,
    inert: np.ndarray,
    grav: np.ndarray,
    q: np.ndarray,
    G: np.ndarray,
    ws: np.ndarray,
    wm: np.ndarray,
) -> None:
    """Generalised gravity ``G(q)`` (N m or N), shape (n,).

    ``G_i = -S_i' sum_{b >= i} m_b (c_b x g; g)``, ``c_b`` the centre of mass of link ``b``.

    The static RNEA (RBDA Table 5.1 with ``dq = ddq = 0``): the gravity wrench of every link
    about the base origin, summed over the subtree and projected on the joint axis.
    """
    n = ji.shape[0]
    kinematics(ji, jf, q, ws)
    gx, gy, gz = grav[0], grav[1], grav[2]
    for i in range(n):
        m = inert[i, 0]
        r00, r01, r02 = ws[i, 0], ws[i, 1], ws[i, 2]
        r10, r11, r12 = ws[i, 3], ws[i, 4], ws[i, 5]
        r20, r21, r22 = ws[i, 6], ws[i, 7], ws[i, 8]
        lx, ly, lz = inert[i, 1], inert[i, 2], inert[i, 3]
        cx = ws[i, 9] + r00 * lx + r01 * ly + r02 * lz
        cy = ws[i, 10] + r10 * lx + r11 * ly + r12 * lz
        cz = ws[i, 11] + r20 * lx + r21 * ly + r22 * lz
        # force needed to hold the link: -(m g) at c, i.e. (c x (-m g); -m g)
        fx, fy, fz = -m * gx, -m * gy, -m * gz
        ws[i, _F] = cy * fz - cz * fy
        ws[i, _F + 1] = cz * fx - cx * fz
        ws[i, _F + 2] = cx * fy - cy * fx
        ws[i, _F + 3], ws[i, _F + 4], ws[i, _F + 5] = fx, fy, fz
    for i in range(n - 1, -1, -1):
        G[i] = _dot6(ws[i, _S : _S + 6], ws[i, _F : _F + 6])
        par = ji[i, 0]
        if par >= 0:
            for k in range(6):
                ws[par, _F + k] += ws[i, _F + k]


@njit(cache=True, _nrt=False)
def mass_matrix(
    ji: np.ndarray,
    jf: np.ndarray,
    inert: np.ndarray,
    q: np.ndarray,
    M: np.ndarray,
    ws: np.ndarray,
    wm: np.ndarray,
) -> None:
    """Joint-space mass matrix ``M(q)``, shape (n, n), by the CRBA (RBDA Table 6.2).

    In the base frame the composite inertia of a subtree is the plain sum of its links'
    inertias, ``Ic_i = I_i + sum_children Ic_c``, and ``M_ji = S_j' Ic_i S_i`` for every
    ancestor ``j`` of ``i``. ``wm`` is unused (every dynamics kernel takes both workspaces).
    """
    kinematics(ji, jf, q, ws)
    mass_matrix_after_kinematics(ji, inert, M, ws)


@njit(cache=True, _nrt=False, fastmath=_FASTMATH)
def mass_matrix_after_kinematics(
    ji: np.ndarray, inert: np.ndarray, M: np.ndarray, ws: np.ndarray
) -> None:
    """:func:`mass_matrix` on the kinematics already in ``ws``.

    Composite inertias are summed as their ten parameters (mass, first moment ``m c`` and the
    rotational inertia about the base origin, ``ws[i, 65:75]``) and applied to ``S_i`` from
    their structure, ``(Io w + h x o; m o + w x h)``.
    """
    n = ji.shape[0]
    for i in range(n):
        for j in range(n):
            M[i, j] = 0.0  # entries of joints on different branches (none in a serial chain)
        m, cx, cy, cz, w00, w01, w02, w11, w12, w22 = _link_com_inertia(inert, ws, i)
        mx, my, mz = m * cx, m * cy, m * cz
        ws[i, _IC] = m
        ws[i, _IC + 1], ws[i, _IC + 2], ws[i, _IC + 3] = mx, my, mz
        ws[i, _IC + 4] = w00 + my * cy + mz * cz
        ws[i, _IC + 5] = w11 + mx * cx + mz * cz
        ws[i, _IC + 6] = w22 + mx * cx + my * cy
        ws[i, _IC + 7] = w01 - mx * cy
        ws[i, _IC + 8] = w02 - mx * cz
        ws[i, _IC + 9] = w12 - my * cz
    for i in range(n - 1, -1, -1):
        par = ji[i, 0]
        if par >= 0:
            for k in range(10):
                ws[par, _IC + k] += ws[i, _IC + k]
        m = ws[i, _IC]
        hx, hy, hz = ws[i, _IC + 1], ws[i, _IC + 2], ws[i, _IC + 3]
        o00, o11, o22 = ws[i, _IC + 4], ws[i, _IC + 5], ws[i, _IC + 6]
        o01, o02, o12 = ws[i, _IC + 7], ws[i, _IC + 8], ws[i, _IC + 9]
        wx, wy, wz = ws[i, _S], ws[i, _S + 1], ws[i, _S + 2]
        ox, oy, oz = ws[i, _S + 3], ws[i, _S + 4], ws[i, _S + 5]
        f0 = o00 * wx + o01 * wy + o02 * wz + hy * oz - hz * oy
        f1 = o01 * wx + o11 * wy + o12 * wz + hz * ox - hx * oz
        f2 = o02 * wx + o12 * wy + o22 * wz + hx * oy - hy * ox
        f3 = m * ox + wy * hz - wz * hy
        f4 = m * oy + wz * hx - wx * hz
        f5 = m * oz + wx * hy - wy * hx
        j = i
        while j >= 0:
            M[j, i] = M[i, j] = (
                ws[j, _S] * f0
                + ws[j, _S + 1] * f1
                + ws[j, _S + 2] * f2
                + ws[j, _S + 3] * f3
                + ws[j, _S + 4] * f4
                + ws[j, _S + 5] * f5
            )
            j = ji[j, 0]


@njit(cache=True, _nrt=False)
def _mass_matrix_6x6(
    ji: np.ndarray,
    jf: np.ndarray,
    inert: np.ndarray,
    q: np.ndarray,
    M: np.ndarray,
    ws: np.ndarray,
    wm: np.ndarray,
) -> None:
    """:func:`mass_matrix` with 6x6 composite inertias, kept in ``wm[:, 1]`` for :func:`coriolis`.

    In the base frame the composite inertia of a subtree is the plain sum of its links'
    inertias, ``Ic_i = I_i + sum_children Ic_c`` (kept in ``wm[i, 1]``), and
    ``M_ji = S_j' Ic_i S_i`` for every ancestor ``j`` of ``i``.
    """
    n = ji.shape[0]
    kinematics(ji, jf, q, ws)
    _body_inertias(inert, ws, wm)
    for i in range(n):
        for j in range(n):
            M[i, j] = 0.0  # entries of joints on different branches (none in a serial chain)
        for r in range(6):
            for c in range(6):
                wm[i, 1, r, c] = wm[i, 0, r, c]
    for i in range(n - 1, -1, -1):
        par = ji[i, 0]
        Ic = wm[i, 1]
        if par >= 0:
            for r in range(6):
                for c in range(6):
                    wm[par, 1, r, c] += Ic[r, c]
        F = ws[i, _U : _U + 6]
        _matvec6(Ic, ws[i, _S : _S + 6], F)
        j = i
        while j >= 0:
            M[j, i] = M[i, j] = _dot6(ws[j, _S : _S + 6], F)
            j = ji[j, 0]


@njit(cache=True, _nrt=False)
def cholesky_solve(M: np.ndarray, b: np.ndarray, x: np.ndarray) -> None:
    """Solve ``M x = b`` for symmetric positive definite ``M``, overwriting ``M`` by its factor.

    In-place Cholesky ``M = L L'`` (lower triangle), then two triangular solves; ``b`` and ``x``
    may be the same array.
    """
    n = M.shape[0]
    for j in range(n):
        s = M[j, j]
        for k in range(j):
            s -= M[j, k] * M[j, k]
        d = np.sqrt(s)
        M[j, j] = d
        inv = 1.0 / d
        for i in range(j + 1, n):
            s = M[i, j]
            for k in range(j):
                s -= M[i, k] * M[j, k]
            M[i, j] = s * inv
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= M[i, k] * x[k]
        x[i] = s / M[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= M[k, i] * x[k]
        x[i] = s / M[i, i]


@njit(cache=True, _nrt=False)
def forward_dynamics_crba(
    ji: np.ndarray,
    jf: np.ndarray,
    inert: np.ndarray,
    grav: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    tau: np.ndarray,
    ddq: np.ndarray,
    M: np.ndarray,
    ws: np.ndarray,
    wm: np.ndarray,
) -> None:
    """Forward dynamics ``ddq = M^-1 (tau - C dq - G)`` by RNEA, CRBA and Cholesky.

    ``M`` (n, n) is a workspace (it receives the Cholesky factor).
    """
    n = ji.shape[0]
    kinematics(ji, jf, q, ws)
    for i in range(n):
        ddq[i] = 0.0
    # bias C dq + G into ddq (the RNEA reads every ddq[i] before it writes any tau[i])
    rnea_after_kinematics(ji, inert, grav, dq, ddq, ddq, ws)
    for i in range(n):
        ddq[i] = tau[i] - ddq[i]
    mass_matrix_after_kinematics(ji, inert, M, ws)
    cholesky_solve(M, ddq, ddq)


@njit(cache=True, _nrt=False, fastmath=_FASTMATH)
def aba(
    ji: np.ndarray,
    jf: np.ndarray,
    inert: np.ndarray,
    grav: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    tau: np.ndarray,
    ddq: np.ndarray,
    ws: np.ndarray,
    wm: np.ndarray,
) -> None:
    """Forward dynamics ``ddq`` (rad/s^2 or m/s^2) by the articulated-body algorithm.

    RBDA Table 7.1, in the base frame (articulated inertias ``wm[i, 1]`` of a subtree are
    summed without change of coordinates). Gravity is the base's acceleration ``-grav``.

    Written out in scalars (6x6 products unrolled, the articulated inertias packed, the
    momentum ``I v`` from the link inertia's structure) and compiled with FMA contraction
    (:data:`_FASTMATH`): about twice as fast as the same algorithm in plain 6x6 loops (1.1
    against 2.2 us for the Panda, measured side by side).
    """
    kinematics(ji, jf, q, ws)
    aba_after_kinematics(ji, inert, grav, dq, tau, ddq, ws, wm)


@njit(cache=True, _nrt=False, fastmath=_FASTMATH)
def aba_after_kinematics(
    ji: np.ndarray,
    inert: np.ndarray,
    grav: np.ndarray,
    dq: np.ndarray,
    tau: np.ndarray,
    ddq: np.ndarray,
    ws: np.ndarray,
    wm: np.ndarray,
) -> None:
    """:func:`aba` on the kinematics already in ``ws`` (:func:`kinematics` at the same ``q``).

    The articulated inertias are kept packed, the upper triangle of each symmetric 6x6 in
    ``ws[i, 75:96]`` row by row; ``wm`` is unused.
    """
    n = ji.shape[0]
    for i in range(n):
        par = ji[i, 0]
        qd = dq[i]
        s0, s1, s2, s3, s4, s5 = (
            ws[i, _S],
            ws[i, _S + 1],
            ws[i, _S + 2],
            ws[i, _S + 3],
            ws[i, _S + 4],
            ws[i, _S + 5],
        )
        if par < 0:
            wx, wy, wz, ux, uy, uz = s0 * qd, s1 * qd, s2 * qd, s3 * qd, s4 * qd, s5 * qd
        else:
            wx = ws[par, _V] + s0 * qd
            wy = ws[par, _V + 1] + s1 * qd
            wz = ws[par, _V + 2] + s2 * qd
            ux = ws[par, _V + 3] + s3 * qd
            uy = ws[par, _V + 4] + s4 * qd
            uz = ws[par, _V + 5] + s5 * qd
        ws[i, _V], ws[i, _V + 1], ws[i, _V + 2], ws[i, _V + 3], ws[i, _V + 4], ws[i, _V + 5] = (
            wx,
            wy,
            wz,
            ux,
            uy,
            uz,
        )
        # c = (v x S) qd
        ws[i, _C] = (wy * s2 - wz * s1) * qd
        ws[i, _C + 1] = (wz * s0 - wx * s2) * qd
        ws[i, _C + 2] = (wx * s1 - wy * s0) * qd
        ws[i, _C + 3] = (wy * s5 - wz * s4 + uy * s2 - uz * s1) * qd
        ws[i, _C + 4] = (wz * s3 - wx * s5 + uz * s0 - ux * s2) * qd
        ws[i, _C + 5] = (wx * s4 - wy * s3 + ux * s1 - uy * s0) * qd
        m, cx, cy, cz, w00, w01, w02, w11, w12, w22 = _link_com_inertia(inert, ws, i)
        mx, my, mz = m * cx, m * cy, m * cz
        ws[i, _IA + 0] = w00 + my * cy + mz * cz
        ws[i, _IA + 1] = w01 - mx * cy
        ws[i, _IA + 2] = w02 - mx * cz
        ws[i, _IA + 3] = 0.0
        ws[i, _IA + 4] = -mz
        ws[i, _IA + 5] = my
        ws[i, _IA + 6] = w11 + mx * cx + mz * cz
        ws[i, _IA + 7] = w12 - my * cz
        ws[i, _IA + 8] = mz
        ws[i, _IA + 9] = 0.0
        ws[i, _IA + 10] = -mx
        ws[i, _IA + 11] = w22 + mx * cx + my * cy
        ws[i, _IA + 12] = -my
        ws[i, _IA + 13] = mx
        ws[i, _IA + 14] = 0.0
        ws[i, _IA + 15] = m
        ws[i, _IA + 16] = 0.0
        ws[i, _IA + 17] = 0.0
        ws[i, _IA + 18] = m
        ws[i, _IA + 19] = 0.0
        ws[i, _IA + 20] = m
        nx, ny, nz, fx, fy, fz = _inertia_times(
            m, cx, cy, cz, w00, w01, w02, w11, w12, w22, wx, wy, wz, ux, uy, uz
        )
        # pA = v x* h
        ws[i, _F] = wy * nz - wz * ny + uy * fz - uz * fy
        ws[i, _F + 1] = wz * nx - wx * nz + uz * fx - ux * fz
        ws[i, _F + 2] = wx * ny - wy * nx + ux * fy - uy * fx
        ws[i, _F + 3] = wy * fz - wz * fy
        ws[i, _F + 4] = wz * fx - wx * fz
        ws[i, _F + 5] = wx * fy - wy * fx
    for i in range(n - 1, -1, -1):
        s0, s1, s2 = ws[i, _S], ws[i, _S + 1], ws[i, _S + 2]
        s3, s4, s5 = ws[i, _S + 3], ws[i, _S + 4], ws[i, _S + 5]
        c0, c1, c2 = ws[i, _C], ws[i, _C + 1], ws[i, _C + 2]
        c3, c4, c5 = ws[i, _C + 3], ws[i, _C + 4], ws[i, _C + 5]
        a00 = ws[i, _IA + 0]
        a01 = ws[i, _IA + 1]
        a02 = ws[i, _IA + 2]
        a03 = ws[i, _IA + 3]
        a04 = ws[i, _IA + 4]
        a05 = ws[i, _IA + 5]
        a11 = ws[i, _IA + 6]
        a12 = ws[i, _IA + 7]
        a13 = ws[i, _IA + 8]
        a14 = ws[i, _IA + 9]
        a15 = ws[i, _IA + 10]
        a22 = ws[i, _IA + 11]
        a23 = ws[i, _IA + 12]
        a24 = ws[i, _IA + 13]
        a25 = ws[i, _IA + 14]
        a33 = ws[i, _IA + 15]
        a34 = ws[i, _IA + 16]
        a35 = ws[i, _IA + 17]
        a44 = ws[i, _IA + 18]
        a45 = ws[i, _IA + 19]
        a55 = ws[i, _IA + 20]
        u0 = a00 * s0 + a01 * s1 + a02 * s2 + a03 * s3 + a04 * s4 + a05 * s5
        u1 = a01 * s0 + a11 * s1 + a12 * s2 + a13 * s3 + a14 * s4 + a15 * s5
        u2 = a02 * s0 + a12 * s1 + a22 * s2 + a23 * s3 + a24 * s4 + a25 * s5
        u3 = a03 * s0 + a13 * s1 + a23 * s2 + a33 * s3 + a34 * s4 + a35 * s5
        u4 = a04 * s0 + a14 * s1 + a24 * s2 + a34 * s3 + a44 * s4 + a45 * s5
        u5 = a05 * s0 + a15 * s1 + a25 * s2 + a35 * s3 + a45 * s4 + a55 * s5
        p0 = a00 * c0 + a01 * c1 + a02 * c2 + a03 * c3 + a04 * c4 + a05 * c5
        p1 = a01 * c0 + a11 * c1 + a12 * c2 + a13 * c3 + a14 * c4 + a15 * c5
        p2 = a02 * c0 + a12 * c1 + a22 * c2 + a23 * c3 + a24 * c4 + a25 * c5
        p3 = a03 * c0 + a13 * c1 + a23 * c2 + a33 * c3 + a34 * c4 + a35 * c5
        p4 = a04 * c0 + a14 * c1 + a24 * c2 + a34 * c3 + a44 * c4 + a45 * c5
        p5 = a05 * c0 + a15 * c1 + a25 * c2 + a35 * c3 + a45 * c4 + a55 * c5
        D = s0 * u0 + s1 * u1 + s2 * u2 + s3 * u3 + s4 * u4 + s5 * u5
        u = tau[i] - (
            s0 * ws[i, _F + 0]
            + s1 * ws[i, _F + 1]
            + s2 * ws[i, _F + 2]
            + s3 * ws[i, _F + 3]
            + s4 * ws[i, _F + 4]
            + s5 * ws[i, _F + 5]
        )
        ws[i, _D] = D
        ws[i, _UU] = u
        ws[i, _U + 0] = u0
        ws[i, _U + 1] = u1
        ws[i, _U + 2] = u2
        ws[i, _U + 3] = u3
        ws[i, _U + 4] = u4
        ws[i, _U + 5] = u5
        par = ji[i, 0]
        if par >= 0:
            Dinv = 1.0 / D
            coef = (u - (u0 * c0 + u1 * c1 + u2 * c2 + u3 * c3 + u4 * c4 + u5 * c5)) * Dinv
            ws[par, _F + 0] += ws[i, _F + 0] + p0 + u0 * coef
            ws[par, _F + 1] += ws[i, _F + 1] + p1 + u1 * coef
            ws[par, _F + 2] += ws[i, _F + 2] + p2 + u2 * coef
            ws[par, _F + 3] += ws[i, _F + 3] + p3 + u3 * coef
            ws[par, _F + 4] += ws[i, _F + 4] + p4 + u4 * coef
            ws[par, _F + 5] += ws[i, _F + 5] + p5 + u5 * coef
            v0 = u0 * Dinv
            v1 = u1 * Dinv
            v2 = u2 * Dinv
            v3 = u3 * Dinv
            v4 = u4 * Dinv
            v5 = u5 * Dinv
            ws[par, _IA + 0] += a00 - v0 * u0
            ws[par, _IA + 1] += a01 - v0 * u1
            ws[par, _IA + 2] += a02 - v0 * u2
            ws[par, _IA + 3] += a03 - v0 * u3
            ws[par, _IA + 4] += a04 - v0 * u4
            ws[par, _IA + 5] += a05 - v0 * u5
            ws[par, _IA + 6] += a11 - v1 * u1
            ws[par, _IA + 7] += a12 - v1 * u2
            ws[par, _IA + 8] += a13 - v1 * u3
            ws[par, _IA + 9] += a14 - v1 * u4
            ws[par, _IA + 10] += a15 - v1 * u5
            ws[par, _IA + 11] += a22 - v2 * u2
            ws[par, _IA + 12] += a23 - v2 * u3
            ws[par, _IA + 13] += a24 - v2 * u4
            ws[par, _IA + 14] += a25 - v2 * u5
            ws[par, _IA + 15] += a33 - v3 * u3
            ws[par, _IA + 16] += a34 - v3 * u4
            ws[par, _IA + 17] += a35 - v3 * u5
            ws[par, _IA + 18] += a44 - v4 * u4
            ws[par, _IA + 19] += a45 - v4 * u5
            ws[par, _IA + 20] += a55 - v5 * u5
    for i in range(n):
        par = ji[i, 0]
        if par < 0:
            a0, a1, a2 = ws[i, _C], ws[i, _C + 1], ws[i, _C + 2]
            a3, a4, a5 = ws[i, _C + 3] - grav[0], ws[i, _C + 4] - grav[1], ws[i, _C + 5] - grav[2]
        else:
            a0 = ws[par, _A] + ws[i, _C]
            a1 = ws[par, _A + 1] + ws[i, _C + 1]
            a2 = ws[par, _A + 2] + ws[i, _C + 2]
            a3 = ws[par, _A + 3] + ws[i, _C + 3]
            a4 = ws[par, _A + 4] + ws[i, _C + 4]
            a5 = ws[par, _A + 5] + ws[i, _C + 5]
        Ua = (
            ws[i, _U] * a0
            + ws[i, _U + 1] * a1
            + ws[i, _U + 2] * a2
            + ws[i, _U + 3] * a3
            + ws[i, _U + 4] * a4
            + ws[i, _U + 5] * a5
        )
        qdd = (ws[i, _UU] - Ua) / ws[i, _D]
        ddq[i] = qdd
        ws[i, _A] = a0 + ws[i, _S] * qdd
        ws[i, _A + 1] = a1 + ws[i, _S + 1] * qdd
        ws[i, _A + 2] = a2 + ws[i, _S + 2] * qdd
        ws[i, _A + 3] = a3 + ws[i, _S + 3] * qdd
        ws[i, _A + 4] = a4 + ws[i, _S + 4] * qdd
        ws[i, _A + 5] = a5 + ws[i, _S + 5] * qdd


@njit(cache=True, _nrt=False)
def coriolis(
    ji: np.ndarray,
    jf: np.ndarray,
    inert: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    C: np.ndarray,
    Mdot: np.ndarray,
    Dk: np.ndarray,
    ws: np.ndarray,
    wm: np.ndarray,
) -> None:
    """The Christoffel Coriolis matrix ``C(q, dq)`` and ``dM/dt`` (both (n, n)).

    ``C_ij = sum_k 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) dq_k``, so that ``C dq`` is the
    velocity-product term of :func:`rnea` and ``dM/dt - 2 C`` is skew-symmetric. The partial
    derivatives of the world-frame CRBA entries ``M_ij = S_i' Ic_j S_j`` (``i`` an ancestor of
    ``j``) follow from ``dS_i/dq_k = S_k x S_i`` and ``dIc/dq_k = S_k x* Ic - Ic S_k x`` for
    everything that joint ``k`` moves (RBDA Sec. 2.11); for a serial chain, with ``i <= j``:

    - ``k <= i``: ``dM_ij/dq_k = 0`` (joint ``k`` moves ``S_i``, ``S_j`` and ``Ic_j`` rigidly);
    - ``i < k <= j``: ``(S_i x S_k)' Ic_j S_j``;
    - ``j < k``: ``(S_i x S_k)' Ic_k S_j + (Ic_k S_i)' (S_j x S_k)``.

    With ``E[:, j] = (dM/dq_j) dq``, ``C = (dM/dt + E - E') / 2``. O(n^3) operations; ``Dk``
    (n, n) is a workspace for one ``dM/dq_k``. Requires a serial chain (``ji[i, 0] == i - 1``).
    """
    n = ji.shape[0]
    _mass_matrix_6x6(
        ji, jf, inert, q, C, ws, wm
    )  # composite inertias in wm[:, 1], Ic S in ws[:, _U]
    for i in range(n):
        for j in range(n):
            Mdot[i, j] = 0.0
    x = ws[0, _T : _T + 6]  # scratch (ws[0] only)
    y = ws[0, _T2 : _T2 + 6]
    # E is accumulated in C (C is only a scratch for M above)
    for i in range(n):
        for j in range(n):
            C[i, j] = 0.0
    for k in range(n):
        Sk = ws[k, _S : _S + 6]
        Ick = wm[k, 1]
        for i in range(n):
            for j in range(i, n):
                if k <= i:
                    d = 0.0
                elif k <= j:
                    _mcross(ws[i, _S : _S + 6], Sk, x)
                    d = _dot6(x, ws[j, _U : _U + 6])
                else:
                    _mcross(ws[i, _S : _S + 6], Sk, x)
                    _matvec6(Ick, ws[j, _S : _S + 6], y)
                    d = _dot6(x, y)
                    _mcross(ws[j, _S : _S + 6], Sk, x)
                    _matvec6(Ick, ws[i, _S : _S + 6], y)
                    d += _dot6(x, y)
                Dk[i, j] = Dk[j, i] = d
        for i in range(n):
            s = 0.0
            for j in range(n):
                Mdot[i, j] += Dk[i, j] * dq[k]
                s += Dk[i, j] * dq[j]
            C[i, k] = s
    for i in range(n):
        for j in range(i, n):
            eij = C[i, j]
            eji = C[j, i]
            C[i, j] = 0.5 * (Mdot[i, j] + eij - eji)
            C[j, i] = 0.5 * (Mdot[j, i] + eji - eij)


@njit(cache=True, _nrt=False)
def energy(
    ji: np.ndarray,
    jf: np.ndarray,
    inert: np.ndarray,
    grav: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    ws: np.ndarray,
    wm: np.ndarray,
) -> tuple[float, float]:
    """Kinetic and potential energy (J): ``sum 1/2 v_i' I_i v_i`` and ``-sum m_i grav' c_i``.

    The potential is zero when every centre of mass is at the base origin's height.
    """
    n = ji.shape[0]
    kinematics(ji, jf, q, ws)
    _body_inertias(inert, ws, wm)
    kin = 0.0
    pot = 0.0
    for i in range(n):
        par = ji[i, 0]
        v = ws[i, _V : _V + 6]
        for k in range(6):
            v[k] = ws[i, _S + k] * dq[i] if par < 0 else ws[par, _V + k] + ws[i, _S + k] * dq[i]
        h = ws[i, _T : _T + 6]
        _matvec6(wm[i, 0], v, h)
        kin += 0.5 * _dot6(v, h)
        pot -= inert[i, 0] * (
            grav[0] * ws[i, _CW] + grav[1] * ws[i, _CW + 1] + grav[2] * ws[i, _CW + 2]
        )
    return kin, pot


@njit(cache=True, _nrt=False)
def jacobian(
    ji: np.ndarray,
    jf: np.ndarray,
    q: np.ndarray,
    link: int,
    placement: np.ndarray,
    J: np.ndarray,
    R: np.ndarray,
    p: np.ndarray,
    ws: np.ndarray,
) -> None:
    """Geometric Jacobian (6, n) of a frame fixed to ``link``, and that frame's pose.

    Rows ``0:3`` map ``dq`` to the linear velocity of the frame's origin, rows ``3:6`` to its
    angular velocity, both in the base frame (Pinocchio's ``LOCAL_WORLD_ALIGNED``); columns of
    joints that do not move ``link`` are zero. ``R`` (3, 3), ``p`` (3,) receive the pose.
    """
    n = ji.shape[0]
    kinematics(ji, jf, q, ws)
    frame_pose(ws, link, placement, R, p)
    for c in range(n):
        for r in range(6):
            J[r, c] = 0.0
    j = link
    while j >= 0:
        wx, wy, wz = ws[j, _S], ws[j, _S + 1], ws[j, _S + 2]
        J[0, j] = ws[j, _S + 3] + wy * p[2] - wz * p[1]
        J[1, j] = ws[j, _S + 4] + wz * p[0] - wx * p[2]
        J[2, j] = ws[j, _S + 5] + wx * p[1] - wy * p[0]
        J[3, j], J[4, j], J[5, j] = wx, wy, wz
        j = ji[j, 0]


@njit(cache=True, _nrt=False)
def link_inertials(
    base: np.ndarray,
    mass_scale: np.ndarray,
    inertia_scale: np.ndarray,
    payload_mass: float,
    payload_link: int,
    payload_com: np.ndarray,
    out: np.ndarray,
) -> None:
    """Link inertial parameters under uncertainty and with a payload, ``out`` (n, 10).

    Link ``i``'s mass becomes ``mass_scale[i] m_i`` (its centre of mass unchanged) and its
    rotational inertia about the centre of mass ``inertia_scale[i] Ic_i``. A point mass
    ``payload_mass`` (kg) at ``payload_com`` (m, in joint ``payload_link``'s frame) is then
    merged into that link: new mass and centre of mass, and the parallel-axis theorem for both
    inertias about the new centre of mass. ``payload_mass = 0`` adds nothing.
    """
    n = base.shape[0]
    for i in range(n):
        out[i, 0] = base[i, 0] * mass_scale[i]
        for k in range(1, 4):
            out[i, k] = base[i, k]
        for k in range(4, 10):
            out[i, k] = base[i, k] * inertia_scale[i]
    if payload_mass != 0.0 and 0 <= payload_link < n:
        i = payload_link
        m1 = out[i, 0]
        m2 = payload_mass
        mt = m1 + m2
        c1 = out[i, 1:4]
        cx = (m1 * c1[0] + m2 * payload_com[0]) / mt
        cy = (m1 * c1[1] + m2 * payload_com[1]) / mt
        cz = (m1 * c1[2] + m2 * payload_com[2]) / mt
        # parallel axis: I_new = I1 + m1 (|d1|^2 1 - d1 d1') + m2 (|d2|^2 1 - d2 d2')
        d1x, d1y, d1z = c1[0] - cx, c1[1] - cy, c1[2] - cz
        d2x, d2y, d2z = payload_com[0] - cx, payload_com[1] - cy, payload_com[2] - cz
        out[i, 4] += m1 * (d1y * d1y + d1z * d1z) + m2 * (d2y * d2y + d2z * d2z)
        out[i, 5] += m1 * (d1x * d1x + d1z * d1z) + m2 * (d2x * d2x + d2z * d2z)
        out[i, 6] += m1 * (d1x * d1x + d1y * d1y) + m2 * (d2x * d2x + d2y * d2y)
        out[i, 7] -= m1 * d1x * d1y + m2 * d2x * d2y
        out[i, 8] -= m1 * d1x * d1z + m2 * d2x * d2z
        out[i, 9] -= m1 * d1y * d1z + m2 * d2y * d2z
        out[i, 0] = mt
        out[i, 1], out[i, 2], out[i, 3] = cx, cy, cz
