"""Joint tracking control: model-based feed-forward plus PID feedback on the joint error.

The reference is the plan resampled at the physics rate (:func:`sample_reference`). The
feed-forward torque comes from MuJoCo inverse dynamics (``mj_inverse``) on the planned q, qd,
qdd, plus the drive's known flow loss and seal friction (:func:`feedforward_torque`). In
pneumatic mode the total torque demand is turned into a valve command: divided by the drive's
torque limit, advanced by the pressure lag (``u + tau_p du/dt``) and passed through a smoothed
inverse of the valve deadband (:class:`PneumaticController`). In servo mode MuJoCo's own
position and velocity servos track the reference and the feed-forward is applied as a joint
force (:class:`ServoController`). Equations in ``docs/validation.md``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout
from numpy.typing import NDArray
from scipy.interpolate import CubicHermiteSpline

from trajbench.errors import InputError
from trajbench.types import N_JOINTS, Trajectory
from trajbench.validate.actuators import valve_opening
from trajbench.validate.drive import BANDWIDTH_HZ, DAMPING
from trajbench.validate.mujoco_model import ExoModel, nominal_inertia, servo_gains

FRICTION_SMOOTHING = 0.05
"""Velocity [rad/s] over which the seal-friction feed-forward changes sign (tanh width)."""

DEADBAND_SMOOTHING = 0.01
"""Command width [-] over which the deadband inverse changes sign (tanh width)."""

_INV_DEADBAND_SMOOTHING = 1.0 / DEADBAND_SMOOTHING

PNEUMATIC_BANDWIDTH = BANDWIDTH_HZ
"""Closed-loop natural frequency of the pneumatic position loop [Hz] (8 Hz; settable per replay,
:class:`~trajbench.validate.drive.DriveSettings`)."""

DAMPING_RATIO = DAMPING
"""Closed-loop damping ratio of the feedback design [-] (1)."""

CONTROL_PERIOD = 0.002
"""Period of the pneumatic controller [s] (500 Hz; the physics runs at the model's timestep)."""

INTEGRAL_FRACTION = 0.2
"""Integral gain as a fraction of kp * omega (a slow integrator for the steady-state error)."""


@dataclass(frozen=True)
class Reference:
    """The plan at the physics rate.

    Attributes:
        t: times [s], shape (M,).
        q: joint angles [rad], shape (M, 4).
        qd: joint velocities [rad/s], shape (M, 4).
        substeps: physics steps per plan sample.
    """

    t: NDArray
    q: NDArray
    qd: NDArray
    substeps: int


def substeps_for(plan_dt: float, timestep: float) -> int:
    """Physics steps per plan sample: ``round(plan_dt / timestep)``, at least 1.

    Raises:
        InputError: when ``plan_dt`` is not (within 1e-6 relative) a multiple of the timestep.
    """
    n = max(1, round(plan_dt / timestep))
    if abs(n * timestep - plan_dt) > 1e-6 * plan_dt:
        raise InputError(
            f"plan dt {plan_dt} s is not a multiple of the physics timestep {timestep} s; "
            "choose a timestep that divides it (ExoModel.with_timestep)",
            field="dt",
            value=plan_dt,
        )
    return n


def timestep_for(plan_dt: float, timestep: float) -> float:
    """The physics timestep nearest to ``timestep`` that divides ``plan_dt`` [s].

    ``plan_dt / round(plan_dt / timestep)`` (at least one step per plan sample); equal to
    ``timestep`` when it already divides ``plan_dt``.
    """
    return plan_dt / max(1, round(plan_dt / timestep))


def control_period_for(plan_dt: float, timestep: float, wanted: float = CONTROL_PERIOD) -> float:
    """The longest controller period <= ``wanted`` that is a whole number of physics steps and
    divides the plan's sample period [s] (the physics timestep at the least)."""
    n_sub = substeps_for(plan_dt, timestep)
    every = max(1, min(n_sub, int(wanted / timestep + 1e-9)))
    while n_sub % every:
        every -= 1
    return every * timestep


def sample_reference(trajectory: Trajectory, timestep: float) -> Reference:
    """Resample a plan at the physics timestep.

    Positions and velocities come from the cubic Hermite interpolant through the plan's samples
    and their finite-difference velocities (``Trajectory.qd``, the derivative rule of every
    metric). Accelerations enter only through the feed-forward (:func:`feedforward_torque`).

    Args:
        trajectory: the plan.
        timestep: physics timestep [s]; must divide ``trajectory.dt``.
    """
    n_sub = substeps_for(trajectory.dt, timestep)
    h = trajectory.dt / n_sub
    t = np.arange((trajectory.n_samples - 1) * n_sub + 1) * h
    spline = CubicHermiteSpline(trajectory.t, trajectory.q, trajectory.qd, axis=0)
    return Reference(t, spline(t), spline(t, 1), n_sub)


def inverse_dynamics(
    mj_model: mujoco.MjModel,
    q: NDArray,
    qd: NDArray,
    qdd: NDArray,
    data: mujoco.MjData | None = None,
) -> NDArray:
    """Joint torques [N m] that produce the given motion, by ``mj_inverse``, shape (M, 4).

    Dry friction (``frictionloss``) is left out (it is compensated separately, smoothly);
    gravity, inertia, Coriolis and joint damping are in.

    Args:
        mj_model: the compiled model (not modified).
        q: joint angles [rad], shape (M, 4).
        qd: joint velocities [rad/s], shape (M, 4).
        qdd: joint accelerations [rad/s^2], shape (M, 4).
        data: a scratch ``MjData`` of ``mj_model`` to reuse (its state is overwritten); None
            allocates one (about 2 ms, which matters to callers that run once a control period).
    """
    m = mj_model
    saved = m.opt.disableflags
    m.opt.disableflags = saved | mujoco.mjtDisableBit.mjDSBL_FRICTIONLOSS
    try:
        d = mujoco.MjData(m) if data is None else data
        out = np.empty_like(q)
        for k in range(q.shape[0]):
            d.qpos[:] = q[k]
            d.qvel[:] = qd[k]
            d.qacc[:] = qdd[k]
            mujoco.mj_inverse(m, d)
            out[k] = d.qfrc_inverse
    finally:
        m.opt.disableflags = saved
    return out


def feedforward_torque(
    model: ExoModel, mj_model: mujoco.MjModel, trajectory: Trajectory, ref: Reference
) -> NDArray:
    """Model-based torque demand of the plan at the physics rate [N m], shape (M, 4).

    ``mj_inverse`` on the plan's own samples (q, and its finite-difference qd, qdd), linearly
    interpolated onto the physics grid, + flow loss ``c_q * qd`` + seal friction
    ``F_c * tanh(qd / w)`` (``w`` = :data:`FRICTION_SMOOTHING`) on the reference velocity.
    """
    at_samples = inverse_dynamics(mj_model, trajectory.q, trajectory.qd, trajectory.qdd)
    tau = np.stack(
        [np.interp(ref.t, trajectory.t, at_samples[:, j]) for j in range(N_JOINTS)], axis=-1
    )
    return with_drive_losses(model, tau, ref.qd)


def with_drive_losses(model: ExoModel, tau: NDArray, qd: NDArray) -> NDArray:
    """``tau`` plus the drives' flow loss ``c_q * qd`` and smoothed seal friction
    ``F_c * tanh(qd / w)`` (``w`` = :data:`FRICTION_SMOOTHING`) [N m], shape of ``tau``.

    Args:
        model: the model (drive parameters).
        tau: rigid-body torque demand [N m], shape (M, 4).
        qd: reference joint velocities [rad/s], shape (M, 4).
    """
    c_q = np.array([d.flow_damping for d in model.drives])
    f_c = np.array([d.cylinder.seal_friction for d in model.drives])
    return tau + c_q * qd + f_c * np.tanh(qd / FRICTION_SMOOTHING)


@dataclass(frozen=True)
class PIDGains:
    """Feedback gains per joint.

    Attributes:
        kp: proportional [N m/rad], shape (4,).
        kd: derivative [N m s/rad], shape (4,).
        ki: integral [N m/(rad s)], shape (4,).
    """

    kp: NDArray
    kd: NDArray
    ki: NDArray


def design_gains(
    model: ExoModel,
    *,
    bandwidth_hz: float | NDArray = PNEUMATIC_BANDWIDTH,
    damping_ratio: float = DAMPING_RATIO,
    mj_model: mujoco.MjModel | None = None,
) -> PIDGains:
    """PID gains from the joint-space inertia at the nominal posture.

    ``kp = I w^2``, ``kd = 2 zeta I w - c_q`` (the drive's flow loss already damps; kd >= 0),
    ``ki = INTEGRAL_FRACTION * kp * w``, with ``w = 2 pi bandwidth_hz`` and ``I`` the diagonal of
    the mass matrix (plus rotor inertia) at mid range of motion (``mj_model`` reuses a compiled
    model). ``bandwidth_hz`` [Hz] is one value for every joint or one a joint, shape (4,).
    """
    inertia = nominal_inertia(model, mj_model)
    w = 2 * np.pi * np.asarray(bandwidth_hz, dtype=float)
    c_q = np.array([d.flow_damping for d in model.drives])
    kp = inertia * w**2
    kd = np.maximum(2 * damping_ratio * inertia * w - c_q, 0.0)
    return PIDGains(kp, kd, INTEGRAL_FRACTION * kp * w)


class PneumaticController:
    """Valve commands from feed-forward plus PID feedback, and the control loop around mj_step.

    Args:
        model: the model (drives: torque limits, deadbands, pressure lags).
        ref: the reference at the physics rate.
        tau_ff: feed-forward torque [N m], shape (M, 4), or None for feedback only.
        gains: feedback gains; None designs them with :func:`design_gains`.
        mj_model: the compiled pneumatic model, reused for the gain design (None compiles one).
        control_period: controller period [s], a multiple of the physics timestep that divides
            the plan's sample period; the command is held in between.
        integral: the error integral per joint [rad s] to start from, 4 values, updated in place
            (the robot link's server carries it from one stream period to the next); None
            starts at zero.
        delay: dead time between the command and the valve, in control periods (0: none); the
            valve holds the first command until the first delayed one arrives.
        noise: added to the angles the controller reads [rad], shape (updates, 4), one row a
            control update (None: a clean measurement); the log keeps the true angles.
    """

    def __init__(
        self,
        model: ExoModel,
        ref: Reference,
        tau_ff: NDArray | None,
        gains: PIDGains | None = None,
        mj_model: mujoco.MjModel | None = None,
        control_period: float = CONTROL_PERIOD,
        integral: list[float] | None = None,
        delay: int = 0,
        noise: NDArray | None = None,
    ) -> None:
        self.delay = int(delay)
        self.noise = None if noise is None else np.asarray(noise, dtype=float).tolist()
        self.gains = gains or design_gains(model, mj_model=mj_model)
        t_max = model.torque_limits
        h = ref.t[1] - ref.t[0] if ref.t.size > 1 else model.timestep
        lag = np.array([d.valve.time_constant for d in model.drives])
        if tau_ff is None:
            u_ff = np.zeros_like(ref.q)
        else:
            # Inverse of the first-order pressure lag: u = (T + tau_p dT/dt) / T_max.
            dtau = np.gradient(tau_ff, h, axis=0) if tau_ff.shape[0] > 2 else 0 * tau_ff
            u_ff = (tau_ff + lag * dtau) / t_max
        kp, kd, ki = self.gains.kp / t_max, self.gains.kd / t_max, self.gains.ki / t_max
        # Everything of u that does not depend on the measurement, per step: u_ff + kp q + kd qd.
        self._base = (u_ff + kp * ref.q + kd * ref.qd).tolist()
        self._q = ref.q.tolist()
        self._coef = [
            (float(kp[j]), float(kd[j]), float(ki[j]), model.drives[j].valve.deadband)
            for j in range(N_JOINTS)
        ]
        every = round(control_period / h)
        if every < 1 or abs(every * h - control_period) > 1e-6 * h or ref.substeps % every:
            raise InputError(
                f"control period {control_period} s must be a multiple of the physics timestep "
                f"{h:g} s that divides the plan's sample period {ref.substeps * h:g} s",
                field="control_period",
                value=control_period,
            )
        self._every = int(every)
        self._h = float(h) * every
        self._integral = [0.0] * N_JOINTS if integral is None else integral
        self.n_steps = len(self._q)
        if self.noise is not None and len(self.noise) < self.updates:
            raise InputError(
                f"sensor noise needs {self.updates} rows (one a control update), got"
                f" {len(self.noise)}",
                field="noise",
            )

    @property
    def updates(self) -> int:
        """Control updates over the reference: one every control period but the last."""
        return len(range(0, self.n_steps - 1, self._every))

    def step(self, k: int, qpos: list[float], qvel: list[float]) -> tuple[list[float], list[bool]]:
        """The valve commands for physics step ``k``.

        ``u = u_ff + (kp e + kd de/dt + ki integral(e)) / T_max``, then the smoothed deadband
        inverse, then clipped to [-1, 1]; the integral stops while a joint is saturated.

        Args:
            k: step index into the reference.
            qpos: measured joint angles [rad], 4 values.
            qvel: measured joint velocities [rad/s], 4 values.

        Returns:
            The valve commands in [-1, 1] (4 values), and per joint whether the demand exceeded
            the drive (|u| > 1 before clipping).
        """
        base, q_ref, integral, h = self._base[k], self._q[k], self._integral, self._h
        u_out = [0.0, 0.0, 0.0, 0.0]
        sat = [False, False, False, False]
        for j, (kp, kd, ki, db) in enumerate(self._coef):
            u = base[j] - kp * qpos[j] - kd * qvel[j] + ki * integral[j]
            u = (1.0 - db) * u + db * math.tanh(u * _INV_DEADBAND_SMOOTHING)  # deadband inverse
            if u > 1.0:
                u, sat[j] = 1.0, True
            elif u < -1.0:
                u, sat[j] = -1.0, True
            else:
                integral[j] += (q_ref[j] - qpos[j]) * h
            u_out[j] = u
        return u_out, sat

    def run(self, m: mujoco.MjModel, d: mujoco.MjData) -> ControlLog:
        """Run the loop over the whole reference from the state in ``d``.

        Per control period: read q, qd; compute the valve commands (:meth:`step`); pass them
        through the valve (:func:`valve_opening`) into ``MjData.ctrl``; advance MuJoCo by
        one control period (pressure lag and torque are MuJoCo actuator dynamics).
        Written for speed (plain floats, cached views): it runs at the control rate.

        Returns:
            The log at the control rate.
        """
        qpos, qvel, ctrl, act_force = d.qpos, d.qvel, d.ctrl, d.actuator_force
        step, control, every = mujoco.mj_step, self.step, self._every
        db0, db1, db2, db3 = (c[3] for c in self._coef)
        qs: list[list[float]] = []
        vs: list[list[float]] = []
        fs: list[list[float]] = []
        ss: list[list[bool]] = []
        noise, delay = self.noise, self.delay
        queue: deque[list[float]] = deque()
        for i, k in enumerate(range(0, self.n_steps - 1, every)):
            qp = qpos.tolist()
            qv = qvel.tolist()
            if noise is None:
                u, sat = control(k, qp, qv)
            else:
                n = noise[i]
                u, sat = control(k, [qp[0] + n[0], qp[1] + n[1], qp[2] + n[2], qp[3] + n[3]], qv)
            opening = [valve_opening(u[0], db0), valve_opening(u[1], db1),
                       valve_opening(u[2], db2), valve_opening(u[3], db3)]  # fmt: skip
            if delay:
                if not queue:
                    queue.extend([opening] * delay)  # the valve holds the first command
                queue.append(opening)
                opening = queue.popleft()
            ctrl[:] = opening
            step(m, d, every)
            qs.append(qp)
            vs.append(qv)
            fs.append(act_force.tolist())
            ss.append(sat)
        qs.append(qpos.tolist())
        vs.append(qvel.tolist())
        fs.append(fs[-1])
        ss.append(ss[-1])
        return ControlLog(
            np.array(qs), np.array(vs), np.array(fs), np.array(ss, dtype=bool), self._h
        )


@dataclass(frozen=True)
class ControlLog:
    """What a control loop recorded, at the control rate.

    Attributes:
        q: joint angles [rad], shape (M, 4), at t = k h_log.
        qd: joint velocities [rad/s], shape (M, 4).
        torque: drive torque on the joints during step k [N m], shape (M, 4).
        saturated: True where the drive could not deliver the demand, shape (M, 4).
        period: time between records h_log [s].
    """

    q: NDArray
    qd: NDArray
    torque: NDArray
    saturated: NDArray
    period: float


class ServoController:
    """Ideal servo mode: MuJoCo position and velocity servos plus the feed-forward joint force.

    The targets do not depend on the measurement (the feedback is inside MuJoCo's servos), so
    the whole replay runs in C with ``mujoco.rollout``.

    Args:
        model: the model definition (servo gains).
        ref: the reference at the physics rate.
        tau_ff: feed-forward torque [N m], shape (M, 4), or None.
        mj_model: the compiled servo model (for the gains; None compiles one).
    """

    def __init__(
        self,
        model: ExoModel,
        ref: Reference,
        tau_ff: NDArray | None,
        mj_model: mujoco.MjModel | None = None,
    ) -> None:
        self.kp, self.kv = servo_gains(model, mj_model)
        self.ref = ref
        self.feedforward = np.zeros_like(ref.q) if tau_ff is None else np.asarray(tau_ff)
        targets = np.concatenate([ref.q, ref.qd], axis=1)[:, _servo_order()]
        self._control = np.concatenate([targets, self.feedforward], axis=1)[:-1]

    def run(self, m: mujoco.MjModel, d: mujoco.MjData) -> ControlLog:
        """Roll the servo model out over the reference from the state in ``d``."""
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        initial = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, d, initial, spec)
        control_spec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_QFRC_APPLIED
        state, _ = rollout.rollout(
            m, d, initial[None], self._control[None], control_spec=control_spec
        )
        # Full-physics state layout: time, qpos, qvel, act, ...
        nq, nv = m.nq, m.nv
        states = np.concatenate([initial[None], state[0]], axis=0)
        q, qd = states[:, 1 : 1 + nq], states[:, 1 + nq : 1 + nq + nv]
        mujoco.mj_setState(m, d, states[-1], spec)
        torque = self.kp * (self.ref.q - q) + self.kv * (self.ref.qd - qd) + self.feedforward
        torque[-1] = torque[-2]
        return ControlLog(q, qd, torque, np.zeros_like(q, dtype=bool), float(m.opt.timestep))


def _servo_order() -> list[int]:
    """Column order of [q (4), qd (4)] matching the servo actuators (q_j, qd_j per joint)."""
    return [i for j in range(N_JOINTS) for i in (j, N_JOINTS + j)]
