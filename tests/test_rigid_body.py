"""n-joint arms from URDF (:mod:`teleopsim.models.rigid_body`) and their compiled dynamics.

The reference is Pinocchio, run on the model its own URDF parser builds from the same file:
``pin.crba``, ``pin.rnea``, ``pin.aba``, ``pin.computeCoriolisMatrix``,
``pin.computeGeneralizedGravity``, ``pin.forwardKinematics`` and ``pin.getFrameJacobian``. The
paper's arm, shipped as a URDF, is also checked against :class:`TwoLinkPlanar`'s closed forms.

Tolerances. Each comparison is ``max |ours - ref| <= tol * scale``, ``scale`` the largest
magnitude of that term over the states compared (at least 1). Both codes compute each term by
a different sequence of some hundred floating-point operations on inputs of that magnitude, so
they agree to a few hundred ulps of the scale (measured 2e-16 to 7e-14 relative); an absolute
tolerance would mean something different for a gravity torque of 50 N m than for a mass-matrix
entry of 0.01 kg m^2. Forward dynamics is compared relative to ``|ddq|`` for the same reason; the
conditioning of ``M`` (up to about 1e4 for the Panda at these states) costs at most four digits.
"""

from __future__ import annotations

import math
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest

from teleopsim._errors import ParameterError
from teleopsim.models import TwoLinkPlanar
from teleopsim.models import _rigid_kernels as rk
from teleopsim.models.rigid_body import ROBOTS, RigidBodyArm, load_robot, robot_urdf_path

pin = pytest.importorskip("pinocchio", reason="Pinocchio (the urdf extra) is the reference")

try:
    metadata.distribution("example-robot-data")
    HAVE_ERD = True
except metadata.PackageNotFoundError:
    HAVE_ERD = False

needs_erd = pytest.mark.skipif(
    not HAVE_ERD,
    reason="example-robot-data is not installed (pip install 'teleopsim[test]'); "
    "the Panda and UR5 URDFs come from it",
)

ROBOT_PARAMS = [
    "two_link_planar",
    pytest.param("panda", marks=needs_erd),
    pytest.param("ur5", marks=needs_erd),
]
N_STATES = 100
TOL = 1e-10


def _pin_model(name: str):
    model = pin.buildModelFromUrdf(str(robot_urdf_path(name)))
    locked = ROBOTS[name].locked
    if locked:
        q_ref = pin.neutral(model)
        ids = []
        for jname, value in locked.items():
            jid = model.getJointId(jname)
            q_ref[model.joints[jid].idx_q] = value
            ids.append(jid)
        model = pin.buildReducedModel(model, ids, q_ref)
    return model


@pytest.fixture(scope="module", params=ROBOT_PARAMS)
def robot(request):
    arm = load_robot(request.param)
    model = _pin_model(request.param)
    return arm, model, model.createData()


def _states(arm: RigidBodyArm, seed: int = 0, count: int = N_STATES):
    """Random states: ``q`` within the URDF's limits (or +-pi), ``dq`` +-2, ``tau``, ``ddq`` +-5."""
    rng = np.random.default_rng(seed)
    n = arm.n_joints
    lo = np.where(np.isfinite(arm.lower), np.maximum(arm.lower, -np.pi), -np.pi)
    hi = np.where(np.isfinite(arm.upper), np.minimum(arm.upper, np.pi), np.pi)
    q = rng.uniform(lo, hi, (count, n))
    dq = rng.uniform(-2.0, 2.0, (count, n))
    tau = rng.uniform(-5.0, 5.0, (count, n))
    ddq = rng.uniform(-5.0, 5.0, (count, n))
    return q, dq, tau, ddq


def _close(name: str, ours: np.ndarray, ref: np.ndarray, tol: float = TOL) -> float:
    ours, ref = np.asarray(ours), np.asarray(ref)
    scale = max(1.0, float(np.max(np.abs(ref))))
    err = float(np.max(np.abs(ours - ref))) / scale
    assert err <= tol, f"{name}: relative error {err:.3e} > {tol:g} (scale {scale:.3g})"
    return err


def _sym(M: np.ndarray) -> np.ndarray:
    return np.triu(M) + np.triu(M, 1).T


# --------------------------------------------------------------------------- description
def test_description_matches_urdf(robot) -> None:
    arm, model, _ = robot
    n = arm.n_joints
    assert n == model.nv == model.nq
    assert arm.joint_names == tuple(model.names[1:])
    np.testing.assert_array_equal(arm.parent, np.arange(n) - 1)
    np.testing.assert_allclose(arm.effort_limit, model.effortLimit, rtol=0, atol=0)
    np.testing.assert_allclose(arm.velocity_limit, model.velocityLimit, rtol=0, atol=0)
    np.testing.assert_allclose(arm.lower, model.lowerPositionLimit, rtol=0, atol=0)
    np.testing.assert_allclose(arm.mass, [model.inertias[i].mass for i in range(1, n + 1)])
    with pytest.raises(ValueError):
        arm.mass[0] = 1.0  # read-only


def test_panda_and_ur5_shapes() -> None:
    if not HAVE_ERD:
        pytest.skip("example-robot-data is not installed")
    panda = load_robot("panda")
    assert panda.n_joints == 7 and panda.joint_names[-1] == "panda_joint7"
    assert panda.link_names[0] == "panda_link1" and panda.ee_name == "panda_hand_tcp"
    np.testing.assert_array_equal(panda.effort_limit, [87, 87, 87, 87, 12, 12, 12])
    ur5 = load_robot("ur5")
    assert ur5.n_joints == 6 and ur5.ee_name == "tool0"


# --------------------------------------------------------------------------- against Pinocchio
def test_dynamics_match_pinocchio(robot) -> None:
    arm, model, data = robot
    ji, jf, inert, grav = arm.kernel_arrays()
    n = arm.n_joints
    ws, wm = rk.workspaces(n)
    M, Mw, C, Md, Dk = (np.empty((n, n)) for _ in range(5))
    tau_o, G, ddq_a, ddq_c = (np.empty(n) for _ in range(4))
    Q, DQ, TAU, DDQ = _states(arm)
    worst: dict[str, float] = {}
    for q, dq, tau, ddq in zip(Q, DQ, TAU, DDQ, strict=True):
        rk.mass_matrix(ji, jf, inert, q, M, ws, wm)
        rk.rnea(ji, jf, inert, grav, q, dq, ddq, tau_o, ws, wm)
        rk.gravity(ji, jf, inert, grav, q, G, ws, wm)
        rk.aba(ji, jf, inert, grav, q, dq, tau, ddq_a, ws, wm)
        rk.forward_dynamics_crba(ji, jf, inert, grav, q, dq, tau, ddq_c, Mw, ws, wm)
        rk.coriolis(ji, jf, inert, q, dq, C, Md, Dk, ws, wm)
        ref_M = _sym(pin.crba(model, data, q))
        ref_aba = pin.aba(model, data, q, dq, tau).copy()
        checks = {
            "crba": (M, ref_M),
            "rnea": (tau_o, pin.rnea(model, data, q, dq, ddq).copy()),
            "gravity": (G, pin.computeGeneralizedGravity(model, data, q).copy()),
            "aba": (ddq_a, ref_aba),
            "crba+cholesky": (ddq_c, ref_aba),
            "coriolis": (C, pin.computeCoriolisMatrix(model, data, q, dq).copy()),
        }
        for key, (ours, ref) in checks.items():
            worst[key] = max(worst.get(key, 0.0), _close(key, ours, ref))
    print(arm.name, {k: f"{v:.1e}" for k, v in worst.items()})


def test_kinematics_match_pinocchio(robot) -> None:
    arm, model, data = robot
    fid = model.getFrameId(arm.ee_name)
    for q in _states(arm, seed=1)[0]:
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        poses = arm.link_poses(q)
        for i in range(arm.n_joints):
            _close(f"oMi[{i}]", poses[i], data.oMi[i + 1].homogeneous)
        J, T = arm.ee_jacobian(q)
        _close("ee pose", T, data.oMf[fid].homogeneous)
        pin.computeJointJacobians(model, data, q)
        _close("ee jacobian", J, pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED))


def test_energy_matches_pinocchio(robot) -> None:
    arm, model, data = robot
    Q, DQ, _, _ = _states(arm, seed=2, count=20)
    for q, dq in zip(Q, DQ, strict=True):
        kin, pot = arm.energy(q, dq)
        assert math.isclose(kin, pin.computeKineticEnergy(model, data, q, dq), rel_tol=1e-12)
        ref = pin.computePotentialEnergy(model, data, q)
        assert abs(pot - ref) <= 1e-12 * max(1.0, abs(ref))


@pytest.mark.parametrize("which", ["mass_scale", "payload"])
def test_uncertainty_and_payload_match_pinocchio(robot, which: str) -> None:
    arm, model0, _ = robot
    n = arm.n_joints
    rng = np.random.default_rng(3)
    model = model0.copy()
    if which == "mass_scale":
        ms, js = rng.uniform(0.8, 1.2, n), rng.uniform(0.7, 1.3, n)
        inert = arm.inertials(mass_scale=ms, inertia_scale=js)
        for i in range(n):
            Y = model.inertias[i + 1]
            model.inertias[i + 1] = pin.Inertia(Y.mass * ms[i], Y.lever, Y.inertia * js[i])
    else:
        mp, off = 1.3, np.array([0.02, -0.01, 0.05])
        inert = arm.inertials(payload=mp, payload_offset=off)  # default link: the end effector
        T = arm.ee_placement
        model.inertias[arm.ee_link + 1] = model.inertias[arm.ee_link + 1] + pin.Inertia(
            mp, T[:3, :3] @ off + T[:3, 3], np.zeros((3, 3))
        )
    data = model.createData()
    for q, dq, tau, ddq in zip(*_states(arm, seed=4, count=30), strict=True):
        _close("crba", arm.mass_matrix(q, inert), _sym(pin.crba(model, data, q)))
        _close("rnea", arm.inverse_dynamics(q, dq, ddq, inert), pin.rnea(model, data, q, dq, ddq))
        _close("aba", arm.forward_dynamics(q, dq, tau, inert), pin.aba(model, data, q, dq, tau))
        _close("G", arm.gravity_torque(q, inert), pin.computeGeneralizedGravity(model, data, q))


def test_payload_on_named_link_matches_pinocchio() -> None:
    arm = load_robot("two_link_planar")
    model = _pin_model("two_link_planar")
    inert = arm.inertials(payload=0.7, payload_link="link1", payload_offset=(0.2, 0.0, 0.1))
    model.inertias[1] = model.inertias[1] + pin.Inertia(
        0.7, np.array([0.2, 0, 0.1]), np.zeros((3, 3))
    )
    data = model.createData()
    for q, dq, _, ddq in zip(*_states(arm, seed=5, count=20), strict=True):
        _close("rnea", arm.inverse_dynamics(q, dq, ddq, inert), pin.rnea(model, data, q, dq, ddq))
    with pytest.raises(ParameterError, match="link"):
        arm.inertials(payload=1.0, payload_link="no_such_link")


# --------------------------------------------------------------------------- structure
def test_skew_symmetry_and_mass_matrix_derivative(robot) -> None:
    arm, _, _ = robot
    h = 1e-6
    for q, dq, _, _ in zip(*_states(arm, seed=6, count=30), strict=True):
        C, Md = arm.coriolis_matrix(q, dq)
        N = Md - 2.0 * C
        scale = max(1.0, float(np.abs(Md).max()))
        assert np.abs(N + N.T).max() <= 1e-12 * scale
        fd = (arm.mass_matrix(q + h * dq) - arm.mass_matrix(q - h * dq)) / (2.0 * h)
        # central difference: truncation h^2 |M'''| ~ 1e-12, rounding eps |M| / h ~ 1e-10
        _close("dM/dt", Md, fd, tol=1e-8)
        # C dq is the velocity-product term of the RNEA
        _close("C dq", C @ dq, arm.inverse_dynamics(q, dq, 0 * dq) - arm.gravity_torque(q))


def test_energy_conserved_unforced(robot) -> None:
    """The unforced, undamped arm conserves T + V: DOP853 at rtol = atol = 1e-12 over 3 s.

    Measured drift (printed with ``-s``), relative to the energy scale: two-link 1.1e-12,
    Panda 2.2e-13, UR5 6.1e-12.
    """
    from scipy.integrate import solve_ivp

    arm, _, _ = robot
    n = arm.n_joints
    ji, jf, inert, grav = arm.kernel_arrays()
    ws, wm = rk.workspaces(n)
    ddq, zero = np.empty(n), np.zeros(n)

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        q, dq = np.ascontiguousarray(x[:n]), np.ascontiguousarray(x[n:])
        rk.aba(ji, jf, inert, grav, q, dq, zero, ddq, ws, wm)
        return np.concatenate([dq, ddq])

    q0, dq0 = _states(arm, seed=7, count=1)[0][0], np.full(n, 0.5)
    sol = solve_ivp(rhs, (0.0, 3.0), np.concatenate([q0, dq0]), "DOP853", rtol=1e-12, atol=1e-12)
    assert sol.success
    E = np.array([sum(arm.energy(x[:n], x[n:])) for x in sol.y.T])
    kin0, pot0 = arm.energy(q0, dq0)
    scale = abs(kin0) + abs(pot0) + float(np.ptp(E))
    drift = float(np.abs(E - E[0]).max()) / scale
    print(f"{arm.name}: relative energy drift {drift:.2e} over 3 s ({len(sol.t)} steps)")
    assert drift < 1e-9


# --------------------------------------------------------------------------- the paper's arm
def test_two_link_urdf_matches_closed_forms() -> None:
    arm = load_robot("two_link_planar")
    ref = TwoLinkPlanar()
    rng = np.random.default_rng(8)
    for _ in range(N_STATES):
        q, dq = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3.0, 3.0, 2)
        M, Cdq, G = ref.terms(q, dq)
        np.testing.assert_allclose(arm.mass_matrix(q), M, rtol=0, atol=1e-12)
        np.testing.assert_allclose(arm.gravity_torque(q), G, rtol=0, atol=1e-12)
        cdq = arm.inverse_dynamics(q, dq, np.zeros(2)) - arm.gravity_torque(q)
        np.testing.assert_allclose(cdq, Cdq, rtol=0, atol=1e-12)
        C, Md = arm.coriolis_matrix(q, dq)
        np.testing.assert_allclose(C, ref.coriolis_matrix(q, dq), rtol=0, atol=1e-12)
        np.testing.assert_allclose(Md, ref.mass_matrix_derivative(q, dq), rtol=0, atol=1e-12)
        kin, pot = arm.energy(q, dq)
        kr, pr = ref.energy(q, dq)
        assert abs(kin - kr) <= 1e-12 and abs(pot - pr) <= 1e-12
        # tip position: (l1 cos q1 + l2 cos(q1 + q2), 0, l1 sin q1 + l2 sin(q1 + q2))
        _, T = arm.ee_jacobian(q)
        tip = [0.5 * (np.cos(q[0]) + np.cos(q.sum())), 0.0, 0.5 * (np.sin(q[0]) + np.sin(q.sum()))]
        np.testing.assert_allclose(T[:3, 3], tip, rtol=0, atol=1e-15)


def test_two_link_urdf_mass_scale_and_payload_match_closed_forms() -> None:
    arm = load_robot("two_link_planar")
    ref = TwoLinkPlanar()
    rng = np.random.default_rng(9)
    for _ in range(20):
        scale, payload = rng.uniform(0.8, 1.2, 2), float(rng.uniform(0.0, 1.0))
        inert = arm.inertials(mass_scale=scale, payload=payload)  # payload at the tip
        q, dq = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3.0, 3.0, 2)
        M, Cdq, G = ref.terms(q, dq, mass_scale=scale, payload=payload)
        np.testing.assert_allclose(arm.mass_matrix(q, inert), M, rtol=0, atol=1e-12)
        np.testing.assert_allclose(arm.gravity_torque(q, inert), G, rtol=0, atol=1e-12)
        cdq = arm.inverse_dynamics(q, dq, np.zeros(2), inert) - arm.gravity_torque(q, inert)
        np.testing.assert_allclose(cdq, Cdq, rtol=0, atol=1e-12)


# --------------------------------------------------------------------------- bad inputs
def _write(tmp_path: Path, body: str, name: str = "arm.urdf") -> Path:
    p = tmp_path / name
    p.write_text(body)
    return p


_LINK = (
    '<link name="{n}"><inertial><mass value="1"/><origin xyz="0.1 0 0"/>'
    '<inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>'
)
_JOINT = (
    '<joint name="{n}" type="{t}"><parent link="{p}"/><child link="{c}"/>'
    '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>'
)


def _robot(*parts: str) -> str:
    return '<?xml version="1.0"?><robot name="t">' + "".join(parts) + "</robot>"


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="must be an existing URDF file") as exc:
        RigidBodyArm.from_urdf(tmp_path / "nope.urdf")
    assert "nope.urdf" in str(exc.value)


@pytest.mark.parametrize(
    ("body", "match"),
    [
        ("<robot name='t'><link name='a'>", "well-formed XML"),
        ("<notrobot/>", "root element must be <robot>"),
        (
            _robot(_LINK.format(n="a"), _JOINT.format(n="j", t="revolute", p="a", c="b")),
            r"joint 'j' <child link>.*must name a <link>",
        ),
        (
            _robot(
                _LINK.format(n="a"),
                _LINK.format(n="b"),
                _JOINT.format(n="j", t="screw", p="a", c="b"),
            ),
            r"joint 'j' type",
        ),
        (
            _robot('<link name="a"><inertial><mass value="heavy"/></inertial></link>'),
            r"link 'a' <inertial><mass value>.*must be a number",
        ),
        (
            _robot('<link name="a"><inertial><mass value="-1"/></inertial></link>'),
            r"link 'a' <inertial><mass value>.*>= 0",
        ),
    ],
)
def test_malformed_urdf(tmp_path: Path, body: str, match: str) -> None:
    p = _write(tmp_path, body)
    with pytest.raises(ParameterError, match=match) as exc:
        RigidBodyArm.from_urdf(p)
    assert str(p) in str(exc.value)


def test_no_actuated_joints(tmp_path: Path) -> None:
    p = _write(
        tmp_path,
        _robot(
            _LINK.format(n="a"), _LINK.format(n="b"), _JOINT.format(n="j", t="fixed", p="a", c="b")
        ),
    )
    with pytest.raises(ParameterError, match="at least one actuated"):
        RigidBodyArm.from_urdf(p)


def test_all_joints_locked_is_no_actuated_joint(tmp_path: Path) -> None:
    p = _write(
        tmp_path,
        _robot(
            _LINK.format(n="a"),
            _LINK.format(n="b"),
            _JOINT.format(n="j", t="revolute", p="a", c="b"),
        ),
    )
    assert RigidBodyArm.from_urdf(p).n_joints == 1
    with pytest.raises(ParameterError, match="at least one actuated"):
        RigidBodyArm.from_urdf(p, locked={"j": 0.0})


def test_unknown_locked_joint(tmp_path: Path) -> None:
    p = _write(
        tmp_path,
        _robot(
            _LINK.format(n="a"),
            _LINK.format(n="b"),
            _JOINT.format(n="j", t="revolute", p="a", c="b"),
        ),
    )
    with pytest.raises(ParameterError, match=r"locked joint: must be a joint of the URDF: j") as e:
        RigidBodyArm.from_urdf(p, locked={"elbow": 0.0})
    assert "'elbow'" in str(e.value)


def test_tree_is_refused(tmp_path: Path) -> None:
    p = _write(
        tmp_path,
        _robot(
            _LINK.format(n="a"),
            _LINK.format(n="b"),
            _LINK.format(n="c"),
            _JOINT.format(n="j1", t="revolute", p="a", c="b"),
            _JOINT.format(n="j2", t="revolute", p="a", c="c"),
        ),
    )
    with pytest.raises(ParameterError, match="serial chain"):
        RigidBodyArm.from_urdf(p)


def test_unknown_end_effector_frame(tmp_path: Path) -> None:
    p = _write(
        tmp_path,
        _robot(
            _LINK.format(n="a"),
            _LINK.format(n="b"),
            _JOINT.format(n="j", t="revolute", p="a", c="b"),
        ),
    )
    with pytest.raises(ParameterError, match="end-effector frame"):
        RigidBodyArm.from_urdf(p, ee_frame="gripper")


@pytest.mark.parametrize("name", ["kuka", "../../etc/passwd", "panda.urdf", ""])
def test_unknown_robot_name_lists_known(name: str) -> None:
    with pytest.raises(ParameterError, match="'panda', 'two_link_planar', 'ur5'"):
        load_robot(name)


@pytest.mark.parametrize(
    ("axes", "kinds"),
    [
        (("0.48 0.6 0.64", "0.6 0 0.8", "1 0 0"), ("revolute", "prismatic", "revolute")),
        (("-1 0 0", "0 0 -1", "0 1 0"), ("revolute", "revolute", "prismatic")),
        (("0 -1 0", "0 0.8 -0.6", "0 0 1"), ("revolute", "revolute", "revolute")),
    ],
)
def test_joint_axes_and_prismatic_match_pinocchio(
    tmp_path: Path, axes: tuple[str, ...], kinds: tuple[str, ...]
) -> None:
    """Unaligned, negative and x/y/z revolute axes and prismatic joints after rotated placements.

    The robots only have aligned revolute axes; this covers the kinematics' other branches.
    """
    origins = (
        'xyz="0.1 0.2 0.3" rpy="0.3 -0.2 0.5"',
        'xyz="0.4 0 0" rpy="0.1 0.7 0"',
        'xyz="0 0.3 -0.1" rpy="-0.4 0.2 1.1"',
    )
    links = [_LINK.format(n=k) for k in "abcd"]
    joints = [
        _JOINT.format(n=f"j{k}", t=kinds[k], p="abcd"[k], c="abcd"[k + 1])
        .replace('xyz="0 0 1"', f'xyz="{axes[k]}"')
        .replace("<axis", f"<origin {origins[k]}/><axis")
        for k in range(3)
    ]
    p = _write(tmp_path, _robot(*links, *joints))
    arm = RigidBodyArm.from_urdf(p)
    assert list(arm.joint_type) == [
        rk.PRISMATIC if k == "prismatic" else rk.REVOLUTE for k in kinds
    ]
    model = pin.buildModelFromUrdf(str(p))
    data = model.createData()
    fid = model.getFrameId(arm.ee_name)
    for q, dq, tau, ddq in zip(*_states(arm, seed=10, count=20), strict=True):
        _close("crba", arm.mass_matrix(q), _sym(pin.crba(model, data, q)))
        _close("rnea", arm.inverse_dynamics(q, dq, ddq), pin.rnea(model, data, q, dq, ddq))
        _close("aba", arm.forward_dynamics(q, dq, tau), pin.aba(model, data, q, dq, tau))
        C, _ = arm.coriolis_matrix(q, dq)
        _close("coriolis", C, pin.computeCoriolisMatrix(model, data, q, dq))
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        _close("ee pose", arm.ee_jacobian(q)[1], data.oMf[fid].homogeneous)


def test_shared_kinematics_entry_points(robot) -> None:
    """One kinematics serves the plant and a nominal model with other inertias, bit for bit."""
    arm, _, _ = robot
    n = arm.n_joints
    ji, jf, inert, grav = arm.kernel_arrays()
    nominal = arm.inertials(mass_scale=0.9, payload=0.5)
    ws, wm = rk.workspaces(n)
    M0, M1 = np.empty((n, n)), np.empty((n, n))
    a0, a1, t0, t1 = (np.empty(n) for _ in range(4))
    for q, dq, tau, ddq in zip(*_states(arm, seed=11, count=10), strict=True):
        rk.aba(ji, jf, inert, grav, q, dq, tau, a0, ws, wm)
        rk.rnea(ji, jf, nominal, grav, q, dq, ddq, t0, ws, wm)
        rk.mass_matrix(ji, jf, nominal, q, M0, ws, wm)
        # from sin/cos supplied by the caller (NumPy's may differ from Numba's in the last bit)
        poses = arm.link_poses(q)
        ws[:, rk._SC] = np.sin(q)
        ws[:, rk._SC + 1] = np.cos(q)
        rk.kinematics_from_trig(ji, jf, q, ws)
        np.testing.assert_allclose(ws[:, 0:9].reshape(n, 3, 3), poses[:, :3, :3], atol=1e-15)
        np.testing.assert_allclose(ws[:, 9:12], poses[:, :3, 3], atol=1e-15)
        # kinematics once, then the plant and the nominal model on it
        rk.kinematics(ji, jf, q, ws)
        rk.aba_after_kinematics(ji, inert, grav, dq, tau, a1, ws, wm)
        rk.rnea_after_kinematics(ji, nominal, grav, dq, ddq, t1, ws)
        rk.mass_matrix_after_kinematics(ji, nominal, M1, ws)
        np.testing.assert_array_equal(a1, a0)
        np.testing.assert_array_equal(t1, t0)
        np.testing.assert_array_equal(M1, M0)


def test_description_pickles() -> None:
    """Arms travel to worker processes (sweeps, Dask)."""
    import pickle

    arm = load_robot("two_link_planar")
    back = pickle.loads(pickle.dumps(arm))
    q = np.array([0.3, -0.4])
    np.testing.assert_array_equal(back.mass_matrix(q), arm.mass_matrix(q))
    assert back.joint_names == ("shoulder", "elbow") and back.ee_name == "tip"
