"""Physics tests of the two-link planar arm (``teleopsim.models``, SPEC 2).

The reference for the rigid-body terms is Pinocchio (``pin.crba``, ``pin.rnea``, ``pin.aba``,
``pin.computeGeneralizedGravity``), run on an independently built model of the same arm: two
revolute joints about z in the x-y plane, point masses at the link ends, gravity ``(0, -g, 0)``.
Pinocchio never sees the closed-form expressions of SPEC 2, so agreement checks the formulas
(including the corrected ``M11`` and ``G1`` of SPEC 6), not just their transcription.

Tolerances
----------
Pinocchio and the kernels are two double-precision evaluations of the same quantities by
different sequences of operations (spatial-algebra recursions against closed forms). Each
entry then carries a rounding error of a few ulps of the *largest summand* that forms it,
which can be much larger than the entry itself (e.g. ``G1`` near ``cos q1 = 0``). The
comparisons therefore use ``rtol = 1e-10`` together with ``atol = 1e-10 * scale``, where
``scale`` is an analytic bound on the magnitude of the summands of that quantity (see
:func:`term_scales`). ``1e-10`` is ~5e5 ulps: generous for rounding (observed errors are
<= 2.3e-15 of the scale over 6000 random states), yet ~1e9 times smaller than the paper's
``M11`` and ``G1`` errata on the non-symmetric arms (the errata test demands a margin of at
least 1e6, see :func:`test_pinocchio_comparison_detects_paper_errata`).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit
from scipy.integrate import solve_ivp

from teleopsim._errors import ParameterError
from teleopsim.models import PAPER_ARM, TwoLinkPlanar
from teleopsim.models import _kernels as mk
from teleopsim.models._kernels import solve_spd

EPS = np.finfo(float).eps
RTOL = 1e-10  # see the module docstring

# The paper's arm (Sec. V) plus two non-symmetric arms. The paper's l1 = l2 hides the M11
# erratum (SPEC 6), and g = 9.81 vs other g exercises the missing-g erratum in G1.
ARMS = {
    "paper": PAPER_ARM,
    # heavy forearm, long upper arm: l1 > l2, m2 > m1
    "long_upper_heavy_tip": TwoLinkPlanar(m1=1.3, m2=2.7, l1=0.9, l2=0.35, g=9.81),
    # light arm with a long forearm under lunar gravity: l2 > l1, g != 9.81
    "long_fore_moon": TwoLinkPlanar(m1=0.6, m2=0.25, l1=0.3, l2=1.1, g=1.62),
}
ASYMMETRIC = [k for k in ARMS if k != "paper"]


# --------------------------------------------------------------------------- reference model
def build_pin_arm(m1: float, m2: float, l1: float, l2: float, g: float):
    """Pinocchio model of the two-link planar arm, built programmatically.

    Joint 1 (RZ) at the origin; joint 2 (RZ) at (l1, 0, 0) in joint 1's frame; point mass m1
    at (l1, 0, 0) in joint 1's frame and m2 at (l2, 0, 0) in joint 2's frame, both with zero
    rotational inertia about their centre of mass. Gravity (0, -g, 0), so q = 0 is the arm
    stretched out horizontally along +x and angles are measured from the horizontal.
    """
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "shoulder")
    model.appendBodyToJoint(
        j1, pin.Inertia(m1, np.array([l1, 0.0, 0.0]), np.zeros((3, 3))), pin.SE3.Identity()
    )
    j2 = model.addJoint(
        j1, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([l1, 0.0, 0.0])), "elbow"
    )
    model.appendBodyToJoint(
        j2, pin.Inertia(m2, np.array([l2, 0.0, 0.0]), np.zeros((3, 3))), pin.SE3.Identity()
    )
    model.gravity.linear = np.array([0.0, -g, 0.0])
    return model, model.createData()


def pin_for(arm: TwoLinkPlanar, mass_scale=(1.0, 1.0), payload: float = 0.0):
    """The Pinocchio twin of ``arm`` with masses ``m1 s0`` and ``m2 s1 + payload``."""
    return build_pin_arm(
        arm.m1 * mass_scale[0], arm.m2 * mass_scale[1] + payload, arm.l1, arm.l2, arm.g
    )


def pin_terms(model, data, q, dq):
    """(M, C dq, G) from Pinocchio. ``crba`` documents only the upper triangle as valid."""
    M = pin.crba(model, data, q).copy()
    M = np.triu(M) + np.triu(M, 1).T
    G = pin.computeGeneralizedGravity(model, data, q).copy()
    Cdq = pin.rnea(model, data, q, dq, np.zeros(2)) - G
    return M, Cdq, G


def term_scales(m1, m2, l1, l2, g, dq):
    """Analytic bounds on the summands of M, C dq and G (the ``atol`` scales).

    |M_ij| <= (m1 + m2) l1^2 + m2 l2^2 + 2 m2 l1 l2 (M11 at cos q2 = 1);
    |G_i| <= g ((m1 + m2) l1 + m2 l2);
    |(C dq)_i| <= m2 l1 l2 (2 |dq1 dq2| + dq2^2) <= 3 m2 l1 l2 max|dq|^2.
    Pinocchio's C dq is rnea(q, dq, 0) - G, so its rounding error also scales with |G|.
    """
    m_s = (m1 + m2) * l1**2 + m2 * l2**2 + 2.0 * m2 * l1 * l2
    g_s = g * ((m1 + m2) * l1 + m2 * l2)
    c_s = 3.0 * m2 * l1 * l2 * float(np.max(np.abs(dq))) ** 2 + g_s
    return m_s, c_s, g_s


def check_against_pin(arm, model, data, q, dq, tau, ddq, mass_scale=None, payload=0.0):
    """Assert M, C dq, G, forward and inverse dynamics of ``arm`` equal Pinocchio's."""
    kw = {} if mass_scale is None else {"mass_scale": mass_scale, "payload": payload}
    s = (1.0, 1.0) if mass_scale is None else mass_scale
    m1, m2 = arm.m1 * s[0], arm.m2 * s[1] + payload
    m_s, c_s, g_s = term_scales(m1, m2, arm.l1, arm.l2, arm.g, dq)

    M_ref, Cdq_ref, G_ref = pin_terms(model, data, q, dq)
    M, Cdq, G = arm.terms(q, dq, **kw)
    np.testing.assert_allclose(M, M_ref, rtol=RTOL, atol=RTOL * m_s, err_msg="M")
    np.testing.assert_allclose(Cdq, Cdq_ref, rtol=RTOL, atol=RTOL * c_s, err_msg="C dq")
    np.testing.assert_allclose(G, G_ref, rtol=RTOL, atol=RTOL * g_s, err_msg="G")

    # Forward dynamics: ddq = M^-1 r with r = tau - C dq - G. Rounding in r (~eps of its
    # summands) is amplified by ||M^-1||, and the solve adds ~cond(M) eps ||ddq||. The atol is
    # 1e-10 * ||M^-1|| * (summand scale of r); the rtol term covers cond(M) eps, which needs
    # cond(M) << 1e6 -- asserted here so a failure is not misread as a model error.
    cond = np.linalg.cond(M_ref)
    assert cond < 1e5, f"reference M too ill-conditioned for a 1e-10 comparison ({cond:.3g})"
    inv_norm = 1.0 / np.linalg.eigvalsh(M_ref)[0]
    r_s = float(np.max(np.abs(tau))) + c_s + g_s
    ddq_ref = pin.aba(model, data, q, dq, tau).copy()
    np.testing.assert_allclose(
        arm.forward_dynamics(q, dq, tau, **kw),
        ddq_ref,
        rtol=RTOL,
        atol=RTOL * inv_norm * r_s,
        err_msg="forward dynamics",
    )

    # Inverse dynamics: tau = M ddq + C dq + G; summands bounded by 2 m_s max|ddq| + c_s + g_s.
    tau_ref = pin.rnea(model, data, q, dq, ddq).copy()
    t_s = 2.0 * m_s * float(np.max(np.abs(ddq))) + c_s + g_s
    np.testing.assert_allclose(
        arm.inverse_dynamics(q, dq, ddq, **kw),
        tau_ref,
        rtol=RTOL,
        atol=RTOL * t_s,
        err_msg="inverse dynamics",
    )


def random_states(rng: np.random.Generator, n: int):
    """``n`` states (q, dq, tau, ddq) over several turns and brisk speeds."""
    q = rng.uniform(-2.0 * np.pi, 2.0 * np.pi, size=(n, 2))
    dq = rng.uniform(-6.0, 6.0, size=(n, 2))
    tau = rng.uniform(-30.0, 30.0, size=(n, 2))
    ddq = rng.uniform(-40.0, 40.0, size=(n, 2))
    return q, dq, tau, ddq


@pytest.fixture(params=list(ARMS), ids=list(ARMS))
def arm_and_pin(request):
    arm = ARMS[request.param]
    model, data = pin_for(arm)
    return arm, model, data


# --------------------------------------------------------------------------- 1. vs Pinocchio
def test_reference_model_conventions():
    """The Pinocchio twin has the geometry SPEC 2 describes (checks the reference itself).

    Hand values: the arm stretched along +x (q = 0) has its tip at (l1 + l2, 0) and the full
    static gravity torque; pointing straight up (q1 = pi/2) it has no gravity torque and
    potential energy g (m1 l1 + m2 (l1 + l2)).
    """
    m1, m2, l1, l2, g = 1.3, 2.7, 0.9, 0.35, 9.81
    model, data = build_pin_arm(m1, m2, l1, l2, g)
    pin.forwardKinematics(model, data, np.zeros(2))
    np.testing.assert_allclose(data.oMi[2].translation, [l1, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(
        data.oMi[2].act(np.array([l2, 0.0, 0.0])), [l1 + l2, 0.0, 0.0], atol=1e-15
    )
    # exact statics, rounding only (few ulps of ~40 N m)
    np.testing.assert_allclose(
        pin.computeGeneralizedGravity(model, data, np.zeros(2)),
        [(m1 + m2) * g * l1 + m2 * g * l2, m2 * g * l2],
        rtol=1e-14,
    )
    up = np.array([np.pi / 2, 0.0])
    # cos(pi/2) = 6e-17 in floating point, so "zero" means below 1e-14 * 40 N m
    np.testing.assert_allclose(pin.computeGeneralizedGravity(model, data, up), 0.0, atol=1e-13)
    assert math.isclose(
        pin.computePotentialEnergy(model, data, up), g * (m1 * l1 + m2 * (l1 + l2)), rel_tol=1e-14
    )


def test_terms_match_pinocchio_random_states(arm_and_pin):
    arm, model, data = arm_and_pin
    rng = np.random.default_rng(20200101)
    for q, dq, tau, ddq in zip(*random_states(rng, 200), strict=True):
        check_against_pin(arm, model, data, q, dq, tau, ddq)


def test_terms_match_pinocchio_special_states(arm_and_pin):
    """Singular and symmetric configurations: stretched, folded, vertical, at rest."""
    arm, model, data = arm_and_pin
    qs = [(0.0, 0.0), (0.0, np.pi), (np.pi / 2, 0.0), (-np.pi / 2, np.pi), (np.pi, -np.pi / 2)]
    dqs = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (-3.0, 3.0)]
    for q in qs:
        for dq in dqs:
            q_, dq_ = np.array(q), np.array(dq)
            check_against_pin(arm, model, data, q_, dq_, np.array([2.0, -1.0]), np.ones(2))


def test_energy_matches_pinocchio(arm_and_pin):
    """model.energy against pin.computeKineticEnergy / computePotentialEnergy.

    Potential zero at the shoulder height in both (Pinocchio's is -sum m_k g . c_k).
    Tolerance 1e-10 relative to the energy scale (kinetic bound m_s max|dq|^2 plus the
    potential bound g_s), by the rounding argument of the module docstring.
    """
    arm, model, data = arm_and_pin
    rng = np.random.default_rng(7)
    q, dq, _, _ = random_states(rng, 100)
    for qi, dqi in zip(q, dq, strict=True):
        m_s, _, g_s = term_scales(arm.m1, arm.m2, arm.l1, arm.l2, arm.g, dqi)
        kinetic, potential = arm.energy(qi, dqi)
        assert math.isclose(
            kinetic,
            pin.computeKineticEnergy(model, data, qi, dqi),
            rel_tol=RTOL,
            abs_tol=RTOL * m_s * float(np.max(np.abs(dqi))) ** 2,
        )
        assert math.isclose(
            potential,
            pin.computePotentialEnergy(model, data, qi),
            rel_tol=RTOL,
            abs_tol=RTOL * g_s,
        )


masses = st.floats(0.2, 5.0, allow_nan=False, allow_infinity=False, allow_subnormal=False)
lengths = st.floats(0.2, 1.5, allow_nan=False, allow_infinity=False, allow_subnormal=False)
gravities = st.floats(0.5, 25.0, allow_nan=False, allow_infinity=False, allow_subnormal=False)


def bounded(lim: float):
    return st.floats(-lim, lim, allow_nan=False, allow_infinity=False, allow_subnormal=False)


def pair(lim: float):
    return st.tuples(bounded(lim), bounded(lim)).map(np.array)


# Parameter ranges keep cond(M) below ~1e4 (mass ratio <= 25, length ratio <= 7.5), so the
# 1e-10 comparison is limited by the model, not by the conditioning (see check_against_pin).
# database=None: do not write a .hypothesis directory into the repository.
@settings(max_examples=200, deadline=None, database=None)
@given(
    m1=masses,
    m2=masses,
    l1=lengths,
    l2=lengths,
    g=gravities,
    q=pair(10.0),
    dq=pair(20.0),
    tau=pair(100.0),
    ddq=pair(100.0),
)
def test_terms_match_pinocchio_property(m1, m2, l1, l2, g, q, dq, tau, ddq):
    arm = TwoLinkPlanar(m1=m1, m2=m2, l1=l1, l2=l2, g=g)
    model, data = build_pin_arm(m1, m2, l1, l2, g)
    check_against_pin(arm, model, data, q, dq, tau, ddq)


@pytest.mark.parametrize("name", ASYMMETRIC)
def test_pinocchio_comparison_detects_paper_errata(name):
    """The reference would reject the paper's uncorrected M11 and G1 (SPEC 6).

    Paper: M11 = m2 l2^2 + l2^2 (m1 + m2) + 2 m2 l1 l2 cos q2 and G1 without g in the first
    term. For l1 != l2 (resp. g != 1) these differ from Pinocchio by far more than the 1e-10
    tolerance, so the comparison above has the power to catch them.
    """
    arm = ARMS[name]
    model, data = pin_for(arm)
    m1, m2, l1, l2, g = arm.m1, arm.m2, arm.l1, arm.l2, arm.g
    m_s, _, g_s = term_scales(m1, m2, l1, l2, g, np.zeros(2))
    q = np.array([0.4, -1.1])
    M_ref, _, G_ref = pin_terms(model, data, q, np.zeros(2))
    m11_paper = m2 * l2**2 + l2**2 * (m1 + m2) + 2 * m2 * l1 * l2 * np.cos(q[1])
    g1_paper = (m1 + m2) * l1 * np.cos(q[0]) + m2 * g * l2 * np.cos(q.sum())
    assert abs(m11_paper - M_ref[0, 0]) > 1e6 * RTOL * m_s
    assert abs(g1_paper - G_ref[0]) > 1e6 * RTOL * g_s
    # ... while the model agrees
    assert abs(arm.mass_matrix(q)[0, 0] - M_ref[0, 0]) <= RTOL * m_s
    assert abs(arm.gravity(q)[0] - G_ref[0]) <= RTOL * g_s


# --------------------------------------------------------------- 2. mass_scale and payload
@pytest.mark.parametrize("name", list(ARMS))
def test_mass_scale_and_payload_match_pinocchio(name):
    """terms(..., mass_scale=s, payload=p) is the arm with masses m1 s0 and m2 s1 + p.

    Scales span the paper's +-10 % and beyond (0.5..1.5), payloads 0..0.5 kg (paper: 0.1 kg).
    """
    arm = ARMS[name]
    rng = np.random.default_rng(31)
    q, dq, tau, ddq = random_states(rng, 40)
    for i in range(len(q)):
        scale = rng.uniform(0.5, 1.5, size=2)
        payload = float(rng.uniform(0.0, 0.5)) if i % 4 else 0.0
        model, data = pin_for(arm, scale, payload)
        check_against_pin(arm, model, data, q[i], dq[i], tau[i], ddq[i], scale, payload)
        # the explicit C matrices must use the same scaled tip mass (same C dq, rounding only)
        _, c_s, _ = term_scales(
            arm.m1 * scale[0], arm.m2 * scale[1] + payload, arm.l1, arm.l2, arm.g, dq[i]
        )
        Cdq = arm.coriolis_vector(q[i], dq[i], mass_scale=scale, payload=payload)
        for fact in ("christoffel", "paper"):
            C = arm.coriolis_matrix(q[i], dq[i], fact, mass_scale=scale, payload=payload)
            np.testing.assert_allclose(C @ dq[i], Cdq, rtol=RTOL, atol=RTOL * c_s)


def test_payload_changes_the_terms():
    """Negative control: a payload is not silently ignored (0.1 kg on the paper arm)."""
    q, dq = np.array([0.3, 0.8]), np.array([1.0, -2.0])
    M0, C0, G0 = PAPER_ARM.terms(q, dq)
    M1, C1, G1 = PAPER_ARM.terms(q, dq, mass_scale=[1.0, 1.0], payload=0.1)
    # M22 = m2 l2^2 grows by exactly 0.1 * 0.25 (rounding only)
    assert math.isclose(M1[1, 1] - M0[1, 1], 0.1 * 0.5**2, rel_tol=1e-12)
    assert not np.allclose(G1, G0, rtol=1e-3)
    assert not np.allclose(C1, C0, rtol=1e-3)


# ---------------------------------------------------------------------- 3. M is SPD
@pytest.mark.parametrize("name", list(ARMS))
def test_mass_matrix_symmetric_positive_definite(name):
    """M = M^T exactly, eigenvalues > 0, and det M equals its closed form.

    Hand derivation: det M = M11 M22 - M12^2 = m2 l1^2 l2^2 (m1 + m2 sin^2 q2) > 0 for m1 > 0,
    with no cancellation on the right, so the model's det (a difference of two products of
    size <= m_s^2) must match to rounding: atol 1e-12 * m_s^2 (~1e4 ulps).
    """
    arm = ARMS[name]
    m1, m2, l1, l2 = arm.m1, arm.m2, arm.l1, arm.l2
    m_s, _, _ = term_scales(m1, m2, l1, l2, arm.g, np.zeros(2))
    rng = np.random.default_rng(3)
    for q in rng.uniform(-2 * np.pi, 2 * np.pi, size=(300, 2)):
        M = arm.mass_matrix(q)
        assert M[0, 1] == M[1, 0]
        eig = np.linalg.eigvalsh(M)
        det_ref = m2 * l1**2 * l2**2 * (m1 + m2 * np.sin(q[1]) ** 2)
        # lambda_min >= det / trace > 0; compare with half of that bound to allow rounding
        assert eig[0] > 0.5 * det_ref / np.trace(M)
        assert math.isclose(np.linalg.det(M), det_ref, rel_tol=1e-12, abs_tol=1e-12 * m_s**2)
        np.linalg.cholesky(M)  # raises LinAlgError if not SPD


# ------------------------------------------------------------------ 4. skew-symmetry
def generic_states(rng: np.random.Generator, n: int):
    """States with |sin q2| >= 0.3 and |dq| >= 0.5, where the paper's C is visibly non-skew."""
    q1 = rng.uniform(-np.pi, np.pi, n)
    q2 = rng.choice([-1.0, 1.0], n) * rng.uniform(0.3047, np.pi - 0.3047, n)  # asin(0.3)
    dq = rng.uniform(0.5, 5.0, (n, 2)) * rng.choice([-1.0, 1.0], (n, 2))
    return np.column_stack([q1, q2]), dq


@pytest.mark.parametrize("name", list(ARMS))
def test_christoffel_factorisation_is_skew(name):
    """N = dM/dt - 2 C(q, dq) is skew for the Christoffel C: N + N^T = 0 and x^T N x = 0.

    Entries of N are O(h |dq|) with h <= m2 l1 l2 and are formed from a handful of products,
    so "zero" means below 1e-12 * m2 l1 l2 max|dq| (~5e3 ulps of the entry scale).
    """
    arm = ARMS[name]
    rng = np.random.default_rng(11)
    q, dq = random_states(rng, 200)[:2]
    for qi, dqi in zip(q, dq, strict=True):
        n_s = arm.m2 * arm.l1 * arm.l2 * float(np.max(np.abs(dqi)))
        N = arm.mass_matrix_derivative(qi, dqi) - 2.0 * arm.coriolis_matrix(qi, dqi)
        np.testing.assert_allclose(N + N.T, 0.0, atol=1e-12 * n_s)
        for x in rng.standard_normal((5, 2)):
            assert abs(x @ N @ x) <= 1e-12 * n_s * (x @ x)


@pytest.mark.parametrize("name", list(ARMS))
def test_paper_factorisation_is_not_skew(name):
    """For the paper's C, N + N^T = h [[4 dq2, -2 dq1], [-2 dq1, 0]] (hand derivation).

    Hence ||N + N^T||_F = 2 |h| sqrt(4 dq2^2 + 2 dq1^2) >= 2 sqrt(2) |h| ||dq||: on generic
    states (|sin q2| >= 0.3, |dq_i| >= 0.5) this is >= 0.85 m2 l1 l2 max|dq|, i.e. ~1e12 times
    the 1e-12 m2 l1 l2 max|dq| skew tolerance above (asserted with a margin of 1e11). The exact
    symmetric part is checked to rounding (1e-12 relative).
    """
    arm = ARMS[name]
    rng = np.random.default_rng(12)
    q, dq = generic_states(rng, 200)
    for qi, dqi in zip(q, dq, strict=True):
        h = arm.m2 * arm.l1 * arm.l2 * np.sin(qi[1])
        N = arm.mass_matrix_derivative(qi, dqi) - 2.0 * arm.coriolis_matrix(qi, dqi, "paper")
        sym = N + N.T
        expected = h * np.array([[4 * dqi[1], -2 * dqi[0]], [-2 * dqi[0], 0.0]])
        n_s = abs(h) * float(np.max(np.abs(dqi)))
        np.testing.assert_allclose(sym, expected, rtol=1e-12, atol=1e-12 * n_s)
        violation = np.linalg.norm(sym)
        assert violation >= 2 * math.sqrt(2) * abs(h) * np.linalg.norm(dqi) * (1 - 1e-12)
        # and in absolute terms: far above the 1e-12 * m2 l1 l2 max|dq| skew tolerance
        assert violation > 1e11 * 1e-12 * arm.m2 * arm.l1 * arm.l2 * np.max(np.abs(dqi))
        # there is an x with x^T N x = x^T (sym/2) x clearly nonzero: x = e1 gives 2 h dq2
        assert math.isclose(N[0, 0], 2 * h * dqi[1], rel_tol=1e-12)


@pytest.mark.parametrize("name", list(ARMS))
def test_factorisations_give_the_same_coriolis_vector(name):
    """C dq is factorisation-independent and equals coriolis_vector (rounding: rtol/atol 1e-12
    relative to m2 l1 l2 max|dq|^2, the size of the summands)."""
    arm = ARMS[name]
    rng = np.random.default_rng(13)
    q, dq = random_states(rng, 200)[:2]
    for qi, dqi in zip(q, dq, strict=True):
        c_s = arm.m2 * arm.l1 * arm.l2 * float(np.max(np.abs(dqi))) ** 2
        Cdq = arm.coriolis_vector(qi, dqi)
        for fact in ("christoffel", "paper"):
            np.testing.assert_allclose(
                arm.coriolis_matrix(qi, dqi, fact) @ dqi, Cdq, rtol=1e-12, atol=1e-12 * c_s
            )


@pytest.mark.parametrize("name", list(ARMS))
def test_mass_matrix_derivative_finite_difference(name):
    """dM/dt along dq against the central difference (M(q + s dq) - M(q - s dq)) / (2 s).

    Error bound used (per entry):
    * truncation: s^2 / 6 * max|d^3 M / ds^3|; M depends on s only through cos(q2 + s dq2)
      with coefficient <= 2 m2 l1 l2, so the bound is s^2 / 3 * m2 l1 l2 |dq2|^3;
    * rounding: each M entry is off by <= ~5 eps m_s, and rounding q + s dq perturbs the
      angle by eps |q2|, i.e. M by 2 m2 l1 l2 eps (|q2| + s |dq2|); the difference divided by
      2 s gives <= (5 eps m_s + 2 m2 l1 l2 eps (|q2| + s |dq2|)) / s, doubled for safety.
    With s = 1e-4 / max(1, max|dq|) these are <= 3.3e-9 m2 l1 l2 |dq2| and ~2e-11 m_s max|dq|.
    The truncation bound is a strict bound on the Taylor remainder (no safety factor); the
    observed error reaches ~0.96 of the total, so the check is sharp.
    """
    arm = ARMS[name]
    rng = np.random.default_rng(14)
    q, dq = random_states(rng, 200)[:2]
    k = arm.m2 * arm.l1 * arm.l2
    m_s, _, _ = term_scales(arm.m1, arm.m2, arm.l1, arm.l2, arm.g, np.zeros(2))
    for qi, dqi in zip(q, dq, strict=True):
        s = 1e-4 / max(1.0, float(np.max(np.abs(dqi))))
        fd = (arm.mass_matrix(qi + s * dqi) - arm.mass_matrix(qi - s * dqi)) / (2 * s)
        trunc = s**2 / 3 * k * abs(dqi[1]) ** 3
        rnd = 2 * (5 * EPS * m_s + 2 * k * EPS * (abs(qi[1]) + s * abs(dqi[1]))) / s
        err = np.max(np.abs(arm.mass_matrix_derivative(qi, dqi) - fd))
        assert err <= trunc + rnd, (err, trunc, rnd)


# ----------------------------------------------------------------- 5. energy and power
def _simulate(arm, y0, tau, t_end=5.0, rhs_terms=None):
    """Integrate the arm under constant torque with the work W = int dq . tau dt appended.

    ``rhs_terms``, if given, replaces ``arm.forward_dynamics`` (for the negative control).
    """
    tau = np.asarray(tau, dtype=float)
    accel = arm.forward_dynamics if rhs_terms is None else rhs_terms

    def rhs(_t, y):
        q, dq = y[:2], y[2:4]
        return np.concatenate([dq, accel(q, dq, tau), [dq @ tau]])

    sol = solve_ivp(
        rhs,
        (0.0, t_end),
        np.append(np.asarray(y0, dtype=float), 0.0),
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        dense_output=False,
        t_eval=np.linspace(0.0, t_end, 201),
    )
    assert sol.success, sol.message
    energy = np.array([sum(arm.energy(y[:2], y[2:4])) for y in sol.y.T])
    return sol, energy


def _energy_scale(arm, energy):
    """Energy scale of a trajectory: the potential bound g_s (J, |V| <= g_s) plus max |E|."""
    _, _, g_s = term_scales(arm.m1, arm.m2, arm.l1, arm.l2, arm.g, np.zeros(2))
    return g_s + float(np.max(np.abs(energy)))


# Conservation tolerance: DOP853 at rtol = atol = 1e-12 keeps each step's local error below
# ~1e-12 of the state; over 5 s (200 to 1100 steps on these swinging double pendulums) the
# accumulated energy error is bounded by ~(steps) x 1e-12 x (energy scale) ~ 1e-9 of the
# scale, and is observed <= 1.2e-11. 1e-8 of the energy scale is tight enough that a
# non-conservative model (a 1 % error in one Coriolis term, see the negative control) fails
# by orders of magnitude.
ENERGY_RTOL = 1e-8
START_STATES = [
    (0.3, 0.5, 0.0, 0.0),  # released from rest
    (-1.2, 2.0, 2.5, -3.0),  # swinging fast
    (np.pi / 2 - 0.01, 0.02, 0.0, 1.0),  # near the upright (unstable) equilibrium
]


@pytest.mark.parametrize("name", list(ARMS))
@pytest.mark.parametrize("y0", START_STATES, ids=["rest", "fast", "upright"])
def test_energy_conserved_without_torque(name, y0):
    arm = ARMS[name]
    sol, energy = _simulate(arm, y0, [0.0, 0.0])
    scale = _energy_scale(arm, energy)
    drift = np.max(np.abs(energy - energy[0]))
    assert drift <= ENERGY_RTOL * scale, (drift, scale)
    # the motion is not trivial: kinetic energy is exchanged with potential energy
    kinetic = np.array([arm.energy(y[:2], y[2:4])[0] for y in sol.y.T])
    assert np.ptp(kinetic) > 1e-3 * scale


def test_energy_check_detects_nonconservative_dynamics():
    """Negative control: scaling the centrifugal term h dq1^2 of joint 2 by 1.01 breaks
    conservation far beyond ENERGY_RTOL, so the conservation test has teeth."""
    arm = ARMS["long_upper_heavy_tip"]

    def wrong_accel(q, dq, tau):
        M, Cdq, G = arm.terms(q, dq)
        Cdq = Cdq * np.array([1.0, 1.01])
        return np.linalg.solve(M, tau - Cdq - G)

    _, energy = _simulate(arm, START_STATES[1], [0.0, 0.0], t_end=2.0, rhs_terms=wrong_accel)
    drift = np.max(np.abs(energy - energy[0]))
    assert drift > 1e3 * ENERGY_RTOL * _energy_scale(arm, energy)


@pytest.mark.parametrize("name", list(ARMS))
def test_power_balance_constant_torque(name):
    """dE/dt = dq . tau under a constant nonzero torque.

    Integrated form: E(t) - E(0) equals the work W(t) = int_0^t dq . tau, integrated alongside
    the state (same tolerance argument as conservation; the scale now includes max |W|).

    Pointwise form, at the saved trajectory points y: the derivative of E along the vector
    field f(y) = (dq, ddq) by a central difference (E(y + s f) - E(y - s f)) / (2 s), with
    s = 1e-6 s. Rounding contributes <= ~10 eps E_scale / s ~ 2e-9 E_scale per second,
    truncation s^2 / 6 |d^3 E / ds^3| ~ 1e-13 E_scale w^3 (w <~ 30 rad/s, so <~ 3e-9 E_scale);
    the tolerance 1e-7 (E_scale / 1 s + |dq . tau|) is ~30 times the larger of the two
    (observed errors <= 0.08 of it).
    """
    arm = ARMS[name]
    _, _, g_s = term_scales(arm.m1, arm.m2, arm.l1, arm.l2, arm.g, np.zeros(2))
    # below the static gravity torque, so the arm swings about a tilted equilibrium instead of
    # spinning up (bounded speeds); the torque still does work of ~30 % of the energy scale
    tau = np.array([0.4 * g_s, 0.3 * arm.m2 * arm.g * arm.l2])
    sol, energy = _simulate(arm, START_STATES[1], tau)
    work = sol.y[4]
    scale = _energy_scale(arm, energy) + float(np.max(np.abs(work)))
    np.testing.assert_allclose(energy - energy[0], work, rtol=0, atol=ENERGY_RTOL * scale)
    assert np.max(np.abs(work)) > 1e-2 * scale  # the torque does real work

    s = 1e-6
    e_scale = _energy_scale(arm, energy)
    for y in sol.y[:4].T:
        q, dq = y[:2], y[2:]
        f = np.concatenate([dq, arm.forward_dynamics(q, dq, tau)])
        yp, ym = y + s * f, y - s * f
        dE = (sum(arm.energy(yp[:2], yp[2:])) - sum(arm.energy(ym[:2], ym[2:]))) / (2 * s)
        power = float(dq @ tau)
        assert abs(dE - power) <= 1e-7 * (e_scale + abs(power)), (dE, power)


# ------------------------------------------------------------------ 6. solve_spd kernel
@pytest.mark.parametrize("n", [1, 2, 3, 5, 7])
def test_solve_spd_matches_numpy(n):
    """solve_spd against numpy.linalg.solve on random SPD matrices.

    Both solvers are backward stable, so their forward errors are <= c n eps cond(A) ||x||;
    the tolerance is 100 n eps cond(A) ||x||_inf (c = 100 covers the constants of Cholesky
    and LU). The residual is checked against the backward-error bound 100 n eps ||A|| ||x||.
    The workspace L and the output x start as NaN, so any read before write would show.
    """
    rng = np.random.default_rng(100 + n)
    for trial in range(50):
        B = rng.standard_normal((n, n))
        # SPD with a spread of eigenvalues (cond up to ~1e4 on some trials)
        A = B @ B.T + (10.0 ** -rng.uniform(0, 3)) * np.eye(n)
        A = 0.5 * (A + A.T)
        b = rng.standard_normal(n) * 10.0 ** rng.uniform(-2, 2)
        A0, b0 = A.copy(), b.copy()
        x = np.full(n, np.nan)
        L = np.full((n, n), np.nan)
        solve_spd(A, b, x, L)
        x_ref = np.linalg.solve(A, b)
        cond = np.linalg.cond(A)
        tol = 100 * n * EPS * cond * float(np.max(np.abs(x_ref)))
        assert np.max(np.abs(x - x_ref)) <= tol, (trial, cond)
        resid = np.max(np.abs(A @ x - b))
        assert resid <= 100 * n * EPS * np.abs(A).sum(axis=1).max() * np.max(np.abs(x)), trial
        # inputs are left untouched
        assert np.array_equal(A, A0)
        assert np.array_equal(b, b0)
        if n > 2:  # L holds the Cholesky factor (lower triangle)
            np.testing.assert_allclose(
                np.tril(L),
                np.linalg.cholesky(A),
                rtol=0,
                atol=100 * n * EPS * np.sqrt(np.abs(A).max()),
            )


def test_solve_spd_on_a_mass_matrix():
    """The n = 2 closed form on the arm's own M: M (M^-1 b) = b to rounding (1e-12 rel)."""
    M = PAPER_ARM.mass_matrix([0.3, 2.9])
    b = np.array([1.5, -0.2])
    x = np.empty(2)
    solve_spd(M, b, x, np.empty((2, 2)))
    np.testing.assert_allclose(M @ x, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())


# ------------------------------------------------------------------------- 7. validation
@pytest.mark.parametrize("field", ["m1", "m2", "l1", "l2", "g"])
@pytest.mark.parametrize("value", [-1.0, 0.0, math.nan, math.inf, -math.inf])
def test_invalid_parameters_raise_parameter_error(field, value):
    with pytest.raises(ParameterError) as info:
        TwoLinkPlanar(**{field: value})
    err = info.value
    assert isinstance(err, ValueError)
    assert err.field == field
    message = str(err)
    assert message.startswith(f"{field}:")
    assert repr(value) in message


def test_negative_mass_message():
    with pytest.raises(ValueError, match=r"^m1: .*-1\.0") as info:
        TwoLinkPlanar(m1=-1.0)
    assert type(info.value) is ParameterError


@pytest.mark.parametrize("value", ["1.0", None, True])
def test_non_numeric_parameters_raise(value):
    with pytest.raises(ParameterError, match=r"^l1: "):
        TwoLinkPlanar(l1=value)


def test_valid_parameters_are_stored_as_floats():
    arm = TwoLinkPlanar(m1=2, m2=1, l1=1, l2=2, g=10)
    assert all(type(getattr(arm, f)) is float for f in ("m1", "m2", "l1", "l2", "g"))
    assert PAPER_ARM == TwoLinkPlanar()  # SPEC 2 paper values are the defaults


def test_unknown_factorisation_raises():
    with pytest.raises(ValueError, match="bogus"):
        PAPER_ARM.coriolis_matrix([0.1, 0.2], [0.3, 0.4], factorisation="bogus")


# ------------------------------------------------------------- 7. stage trigonometry kernel
@given(
    st.floats(-20.0, 20.0),
    st.floats(-20.0, 20.0),
    st.floats(-0.06, 0.06),
    st.floats(-0.06, 0.06),
)
@settings(max_examples=400, deadline=None)
def test_trig2_near_matches_libm(q1, q2, d1, d2):
    # a stage's sines and cosines, rotated from the node's by short series (or recomputed for
    # increments above SMALL_ANGLE), agree with libm's to a few roundings; the reference is
    # math.cos/sin of the stage angle itself
    qn = (q1, q2)
    node = mk.trig2.py_func(0, *qn)  # libm at the node
    q = (q1 + d1, q2 + d2)
    got = mk.trig2_near.py_func(0, q[0], q[1], qn[0], qn[1], *node)
    want = (math.cos(q[0]), math.sin(q[0]), math.cos(q[1]), math.sin(q[1]))
    np.testing.assert_allclose(got, want, rtol=0, atol=4 * EPS)
    # the compiled kernel is the same arithmetic
    assert _trig2_near_compiled(q[0], q[1], qn[0], qn[1], *node) == got


@njit
def _trig2_near_compiled(q1, q2, q1n, q2n, c1n, s1n, c2n, s2n):
    return mk.trig2_near(0, q1, q2, q1n, q2n, c1n, s1n, c2n, s2n)


def test_small_angle_series_truncation():
    # the series of _sincos_small against math at the largest increment it is used for:
    # within a rounding of sin d and 1 - cos d (computed stably as 2 sin^2(d/2))

    for d in np.linspace(-mk.SMALL_ANGLE, mk.SMALL_ANGLE, 2001):
        sd, vc = mk._sincos_small.py_func(float(d))
        assert abs(sd - math.sin(d)) <= EPS * abs(math.sin(d))
        assert abs(vc - 2.0 * math.sin(d / 2.0) ** 2) <= 2 * EPS * abs(vc) + 1e-300
