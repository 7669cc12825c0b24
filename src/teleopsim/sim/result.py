"""The result of one simulation: logged signals, status, metrics and writers."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from teleopsim import metrics as _metrics
from teleopsim.models.base import FloatArray
from teleopsim.sim import _kernel

if TYPE_CHECKING:
    import pandas as pd
    import xarray as xr

    from teleopsim.sim.scenario import Scenario

__all__ = ["ARMS", "ARM_TAGS", "SimulationDiverged", "SimulationResult"]

ARMS = ("master", "slave")
ARM_TAGS = {"master": "m", "slave": "s"}

_SURFACE_IN_RAD = ("nftsmc", "anftsmc")  # s of (6) is in rad; s = e2 + lam e1 in rad/s
_REF_NAME = "reference position (master: q_md, slave: delayed q_sd)"
# rho = c0_hat + c1_hat ||q|| + c2_hat ||q'||^2 is an acceleration (rad/s^2), eq. (16)
_ESTIMATE_UNITS = {"c0_hat": "rad s-2", "c1_hat": "s-2", "c2_hat": "rad-1"}


class SimulationDiverged(RuntimeError):
    """Raised by ``simulate(..., raise_on_failure=True)`` for a diverged run."""

    def __init__(self, message: str, result: SimulationResult) -> None:
        super().__init__(message)
        self.result = result


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Signals logged at the control samples of one run.

    Arrays with an arm axis have it first (0 master, 1 slave), then the sample axis.

    Attributes
    ----------
    scenario : Scenario
        The scenario that was run.
    t : ndarray, shape (N,)
        Sample times (s).
    delay : ndarray, shape (N,)
        ``T(t)`` at the samples (s).
    q, dq : ndarray, shape (2, N, n)
        Joint positions (rad) and velocities (rad/s).
    qr, dqr : ndarray, shape (2, N, n)
        Each arm's reference and its velocity: ``q_md`` for the master, the delayed
        ``q_sd`` for the slave.
    u : ndarray, shape (2, N, n)
        Control torques (N m).
    s : ndarray, shape (2, N, n)
        Sliding variables.
    chat : ndarray, shape (2, N, 3)
        Controller state (ANFTSMC's ``c0_hat, c1_hat, c2_hat``; zeros for other laws).
    mass : ndarray, shape (2, N, n_masses)
        True masses including payload (kg).
    status : str
        ``"ok"`` or ``"diverged"``.
    message : str
        Empty if ok; otherwise when and why the run stopped.
    t_fail : float or None
        Time of the failure.
    wall_time : float
        Seconds spent in the compiled loop.
    """

    scenario: Scenario
    t: FloatArray
    delay: FloatArray
    q: FloatArray
    dq: FloatArray
    qr: FloatArray
    dqr: FloatArray
    u: FloatArray
    s: FloatArray
    chat: FloatArray
    mass: FloatArray
    status: str
    message: str
    t_fail: float | None
    wall_time: float
    _cache: dict[str, Any] = field(default_factory=dict, repr=False)

    @classmethod
    def from_buffers(
        cls,
        scenario: Scenario,
        b: dict[str, np.ndarray],
        status: int,
        n_logged: int,
        t_fail: float,
        fail_arm: int,
        wall: float,
    ) -> SimulationResult:
        """Wrap the kernel's output buffers (trimmed to ``n_logged`` rows)."""
        k = n_logged
        arms = (scenario.master, scenario.slave)
        nominal = np.stack([a.model.nominal_masses() for a in arms])  # (2, nm)
        mass = b["log_scale"][:, :k] * nominal[:, None, :]
        mass[:, :, -1] += b["log_payload"][:, :k]
        if status == _kernel.OK:
            st, msg, tf = "ok", "", None
        else:
            arm = ARMS[fail_arm]
            if status == _kernel.NONFINITE:
                why = f"the {arm}'s state became non-finite"
            else:
                why = (
                    f"a {arm} joint speed exceeded simulation.max_joint_speed = "
                    f"{scenario.simulation.max_joint_speed:g} rad/s"
                )
            st, msg, tf = "diverged", f"diverged at t = {t_fail:.6g} s: {why}", t_fail
        return cls(
            scenario=scenario,
            t=b["log_t"][:k].copy(),
            delay=b["log_T"][:k].copy(),
            q=b["log_q"][:, :k].copy(),
            dq=b["log_dq"][:, :k].copy(),
            qr=b["log_qr"][:, :k].copy(),
            dqr=b["log_dqr"][:, :k].copy(),
            u=b["log_u"][:, :k].copy(),
            s=b["log_s"][:, :k].copy(),
            chat=b["log_xc"][:, :k].copy(),
            mass=mass,
            status=st,
            message=msg,
            t_fail=tf,
            wall_time=wall,
        )

    @property
    def ok(self) -> bool:
        """``True`` if the run finished its horizon."""
        return self.status == "ok"

    # ----------------------------------------------------------------- derived signals
    def error(self, arm: str) -> FloatArray:
        """Tracking error ``e1 = q_r - q`` of ``arm`` against its own reference, (N, n)."""
        a = ARMS.index(arm)
        return self.qr[a] - self.q[a]

    @property
    def mismatch(self) -> FloatArray:
        """Master-slave mismatch ``q_m(t) - q_s(t)``, (N, n): set by the delay (SPEC 7)."""
        return self.q[0] - self.q[1]

    @property
    def metrics(self) -> dict[str, Any]:
        """Metrics of SPEC 8 for both arms and for the master-slave mismatch."""
        if "metrics" not in self._cache:
            self._cache["metrics"] = self._compute_metrics()
        return self._cache["metrics"]

    def _compute_metrics(self) -> dict[str, Any]:
        ms = self.scenario.metrics
        t = self.t
        late_start = self.scenario.simulation.t_end - ms.late_window
        out: dict[str, Any] = {
            "scenario": self.scenario.id,
            "status": self.status,
            "message": self.message,
            "t_fail": self.t_fail,
            "t_end": float(t[-1]) if len(t) else 0.0,
            "settling_band": ms.settling_band,
            "late_window": ms.late_window,
        }
        late = _metrics.window_mask(t, late_start)
        for a, arm in enumerate(ARMS):
            ctrl = self.scenario.arm(arm).controller
            entry: dict[str, Any] = {
                "controller": ctrl.kind,
                "tracking": _metrics.signal_metrics(
                    t, self.error(arm), ms.settling_band, late_start
                ),
                "effort": _metrics.control_effort(t, self.u[a]),
                "chattering": _metrics.chattering(t, self.u[a]),
                "chattering_late": _metrics.chattering(t[late], self.u[a][late]),
            }
            if ctrl.state_dim:
                x = self.chat[a][:, : ctrl.state_dim]
                entry["adaptive"] = {
                    "final": [float(v) for v in x[-1]],
                    "drift_rate_late": _metrics.drift_rate(t[late], x[late]),
                }
            out[arm] = entry
        out["mismatch"] = _metrics.signal_metrics(t, self.mismatch, ms.settling_band, late_start)
        return out

    # ----------------------------------------------------------------- tables and files
    def columns(self) -> dict[str, FloatArray]:
        """Every logged signal as named columns, joints numbered from 1.

        ``t, delay``, then per arm tag ``m``/``s``: ``q{arm}{j}``, ``dq{arm}{j}``,
        ``q{arm}d{j}`` (the reference), ``dq{arm}d{j}``, ``u{arm}{j}``, ``s{arm}{j}``,
        ``chat{arm}{k}`` (adaptive controllers), ``mass{arm}{k}`` (true masses).
        """
        cols: dict[str, FloatArray] = {"t": self.t, "delay": self.delay}
        n = self.q.shape[2]
        for a, arm in enumerate(ARMS):
            tag = ARM_TAGS[arm]
            for name, arr in (("q", self.q), ("dq", self.dq)):
                for j in range(n):
                    cols[f"{name}{tag}{j + 1}"] = arr[a, :, j]
            for j in range(n):
                cols[f"q{tag}d{j + 1}"] = self.qr[a, :, j]
            for j in range(n):
                cols[f"dq{tag}d{j + 1}"] = self.dqr[a, :, j]
            for name, arr in (("u", self.u), ("s", self.s)):
                for j in range(n):
                    cols[f"{name}{tag}{j + 1}"] = arr[a, :, j]
            if self.scenario.arm(arm).controller.state_dim:
                for k in range(self.scenario.arm(arm).controller.state_dim):
                    cols[f"chat{tag}{k}"] = self.chat[a, :, k]
            for k in range(self.mass.shape[2]):
                cols[f"mass{tag}{k + 1}"] = self.mass[a, :, k]
        return cols

    def to_dataframe(self) -> pd.DataFrame:
        """The :meth:`columns` as a pandas DataFrame (needs the ``io`` extra)."""
        from teleopsim.io import require

        pd = require("pandas", "to_dataframe()")
        return pd.DataFrame(self.columns())

    def to_dataset(self) -> xr.Dataset:
        """The signals as a labelled xarray Dataset (needs the ``io`` extra).

        Dimensions ``arm`` (``"master"``, ``"slave"``), ``t`` (s) and ``joint`` (1, 2, ...);
        variables ``q, dq, qr, dqr, u, s`` on ``(arm, t, joint)``, ``mass`` on
        ``(arm, t, mass_name)``, ``delay`` on ``t`` and, if an arm is adaptive, its estimates
        (``c0_hat`` ...) on ``(arm, t)`` (NaN for an arm without them). Every variable has
        CF ``units`` and ``long_name`` attributes, so that ``ds.q.sel(arm="slave", joint=1)``
        is the slave's first joint in rad.
        """
        from teleopsim.io import require

        xr = require("xarray", "to_dataset()")
        arm_joint = ("arm", "t", "joint")
        s_units = {
            arm: "rad" if self.scenario.arm(arm).controller.kind in _SURFACE_IN_RAD else "rad s-1"
            for arm in ARMS
        }
        s_attrs = {"units": s_units["master"], "long_name": "sliding variable"}
        if s_units["master"] != s_units["slave"]:  # e.g. PD master, NFTSMC slave
            s_attrs = {
                "units": "1",
                "long_name": "sliding variable (its unit differs between the arms)",
                "units_master": s_units["master"],
                "units_slave": s_units["slave"],
            }
        data: dict[str, Any] = {
            "delay": ("t", self.delay, {"units": "s", "long_name": "communication delay T(t)"}),
            "q": (arm_joint, self.q, {"units": "rad", "long_name": "joint position"}),
            "dq": (arm_joint, self.dq, {"units": "rad s-1", "long_name": "joint velocity"}),
            "qr": (arm_joint, self.qr, {"units": "rad", "long_name": _REF_NAME}),
            "dqr": (arm_joint, self.dqr, {"units": "rad s-1", "long_name": _REF_NAME + " rate"}),
            "u": (arm_joint, self.u, {"units": "N m", "long_name": "control torque"}),
            "s": (arm_joint, self.s, s_attrs),
            "mass": (
                ("arm", "t", "mass_name"),
                self.mass,
                {"units": "kg", "long_name": "true mass, payload included"},
            ),
        }
        names = dict.fromkeys(
            n for arm in ARMS for n in self.scenario.arm(arm).controller.state_names
        )
        for name in names:
            est = np.full(self.chat.shape[:2], np.nan)
            for a, arm in enumerate(ARMS):
                own = self.scenario.arm(arm).controller.state_names
                if name in own:
                    est[a] = self.chat[a, :, own.index(name)]
            attrs = {"units": _ESTIMATE_UNITS.get(name, "1"), "long_name": f"estimate {name}"}
            data[name] = (("arm", "t"), est, attrs)
        coords = {
            "arm": ("arm", list(ARMS), {"long_name": "arm"}),
            "t": ("t", self.t, {"units": "s", "long_name": "time", "standard_name": "time"}),
            "joint": (
                "joint",
                np.arange(1, self.q.shape[2] + 1),
                {"units": "1", "long_name": "joint number"},
            ),
            "mass_name": (
                "mass_name",
                list(self.scenario.master.model.mass_names),
                {"long_name": "model mass parameter"},
            ),
        }
        ds = xr.Dataset(data, coords=coords)
        ds.attrs.update(
            {
                "Conventions": "CF-1.8",
                "title": f"teleopsim run of {self.scenario.id}",
                "scenario": self.scenario.id,
                "status": self.status,
                "message": self.message,
                "scenario_toml": self.scenario.to_toml(),
            }
        )
        return ds

    def to_csv(self, path: str | Path) -> None:
        """Write :meth:`columns` as CSV, one row per logged sample, full precision."""
        from teleopsim.io import write_csv

        write_csv(path, self.columns())

    def to_netcdf(self, path: str | Path) -> None:
        """Write the signals as NetCDF (xarray; h5netcdf if installed, else NetCDF3)."""
        from teleopsim.io import write_netcdf

        write_netcdf(path, self)

    def to_mat(self, path: str | Path) -> None:
        """Write the signals as a MATLAB ``.mat`` file (``scipy.io.savemat``)."""
        from teleopsim.io import write_mat

        write_mat(path, self)
