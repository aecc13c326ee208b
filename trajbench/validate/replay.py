"""Replay a planned trajectory on the MuJoCo model and measure the executed motion.

:func:`replay` starts the model at rest in the plan's first posture (the drives already holding
it), runs the tracking controller and MuJoCo at the model's timestep, and returns a
:class:`ReplayResult`: the executed angles on the plan's grid, the tracking error (executed minus
planned) and the metrics the store keeps (:meth:`ReplayResult.rows`, names prefixed ``exec_``).
Metric definitions in ``docs/validation.md``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np
from numpy.typing import NDArray

from trajbench.errors import InputError
from trajbench.types import N_JOINTS, Trajectory
from trajbench.validate.controller import (
    PIDGains,
    PneumaticController,
    Reference,
    ServoController,
    control_period_for,
    design_gains,
    feedforward_torque,
    inverse_dynamics,
    sample_reference,
    timestep_for,
    with_drive_losses,
)
from trajbench.validate.drive import DriveSettings
from trajbench.validate.mujoco_model import MODES, ExoModel

METRIC_PREFIX = "exec_"
"""Prefix of every executed-motion metric name."""


@dataclass(frozen=True)
class ReplayResult:
    """The executed motion of one plan and its metrics.

    Attributes:
        mode: ``"pneumatic"`` or ``"servo"``.
        planned: the plan that was replayed.
        executed: the executed joint angles on the plan's grid (same dt and N).
        error: tracking error executed - planned [rad], shape (N, 4).
        torque: drive torque on the joints [N m], shape (N, 4), on the plan's grid.
        power: mechanical power of the drives torque * velocity [W], shape (N, 4), plan grid.
        saturated: True where a drive was saturated [-], shape (N, 4), plan grid.
        metrics: per-joint summary values, name -> shape (4,) (units in ``docs/validation.md``).
        totals: whole-motion values (the store's joint ``"all"``), name -> float.
        timestep: physics timestep [s].
        control_period: period of the controller and of the logs behind the metrics [s].
        wall_time_s: wall time of the replay after compiling (resampling, feed-forward, control
            and physics loop) [s]; not stored as a metric.
        warnings: MuJoCo warnings raised during the run (e.g. a diverging simulation).
        drive: the drive settings of a pneumatic replay (None: servo mode or the link), stored
            as ``exec_drive_*`` rows.
    """

    mode: str
    planned: Trajectory
    executed: Trajectory
    error: NDArray
    torque: NDArray
    power: NDArray
    saturated: NDArray
    metrics: dict[str, NDArray] = field(default_factory=dict)
    totals: dict[str, float] = field(default_factory=dict)
    timestep: float = 0.001
    control_period: float = 0.001
    wall_time_s: float = 0.0
    warnings: tuple[str, ...] = ()
    drive: DriveSettings | None = None

    @property
    def ok(self) -> bool:
        """True when MuJoCo raised no warning (a diverged simulation makes the metrics void)."""
        return not self.warnings

    @property
    def real_time_factor(self) -> float:
        """Simulated time over :attr:`wall_time_s` [-]."""
        return self.planned.duration / self.wall_time_s if self.wall_time_s > 0 else float("inf")

    @property
    def rms_error(self) -> NDArray:
        """RMS tracking error per joint [rad], shape (4,)."""
        return self.metrics["rms_err"]

    @property
    def max_error(self) -> NDArray:
        """Largest absolute tracking error per joint [rad], shape (4,)."""
        return self.metrics["max_err"]

    def rows(self, prefix: str = METRIC_PREFIX) -> list[tuple[str, str, float]]:
        """Long-form metric rows ``(joint, name, value)``: joint ``"1".."4"`` or ``"all"``."""
        out: list[tuple[str, str, float]] = []
        for name, value in self.metrics.items():
            out.extend((str(j + 1), prefix + name, float(value[j])) for j in range(N_JOINTS))
            if name in self.totals:
                out.append(("all", prefix + name, float(self.totals[name])))
        if self.drive is not None and prefix == METRIC_PREFIX:
            out.extend(self.drive.rows())
        return out

    def series(self) -> dict[str, NDArray]:
        """Time series for the store, each shape (N, 4) on the plan's grid (``step`` = dt):
        ``tracking_error`` [rad], ``torque`` [N m], ``power`` [W]."""
        return {"tracking_error": self.error, "torque": self.torque, "power": self.power}


def replay(
    trajectory: Trajectory,
    model: ExoModel,
    *,
    mode: str = "pneumatic",
    feedforward: bool = True,
    gains: PIDGains | None = None,
    mj_model: mujoco.MjModel | None = None,
    control_period: float | None = None,
    drive: DriveSettings | None = None,
) -> ReplayResult:
    """Play a trajectory on the MuJoCo model.

    Args:
        trajectory: the plan (angles [rad], shape (N, 4), uniform dt [s]). When the model's
            timestep does not divide dt, the nearest timestep that does is used
            (:func:`~trajbench.validate.controller.timestep_for`).
        model: the model definition.
        mode: ``"pneumatic"`` (valves, pressure lag, torque limits, deadband) or ``"servo"``
            (ideal position + velocity servos of unlimited torque).
        feedforward: add the inverse-dynamics feed-forward (True), or feedback only.
        gains: pneumatic feedback gains; None designs them from the model
            (:func:`~trajbench.validate.controller.design_gains`).
        mj_model: a model compiled from ``model.to_xml(mode)`` to reuse (its timestep must
            divide dt); None compiles one.
        control_period: pneumatic mode: controller period [s], a multiple of the timestep that
            divides dt; None takes the longest such period up to 2 ms (500 Hz)
            (:func:`~trajbench.validate.controller.control_period_for`). The metrics come from
            logs at this rate.
        drive: pneumatic mode: valve, supply pressure, gain design and feed-forward share
            (:class:`~trajbench.validate.drive.DriveSettings`); they replace the model's valves
            and supply pressure and set the gains. None: the model's drives and the default
            gains (``gains`` if given). A feed-forward share below 1 starts the integrator at
            the rest of the holding torque, so the arm is held at the start as with the full
            feed-forward.

    Returns:
        The executed motion and its metrics (with the drive settings' rows in pneumatic mode).

    Raises:
        InputError: unknown mode, an ``mj_model`` whose timestep does not divide dt, a control
            period that does not fit, or both ``gains`` and ``drive``.
    """
    if mode not in MODES:
        raise InputError(f"unknown mode {mode!r}; valid: {MODES}", field="mode", value=mode)
    if drive is not None and gains is not None:
        raise InputError("give gains or drive settings, not both", field="gains")
    if mode == "pneumatic" and drive is not None:
        model = replace(model, drives=drive.drives(model.drives))
    elif mode == "pneumatic" and gains is None:
        drive = DriveSettings.of_drives(model.drives)  # None when the joints' valves differ
    else:
        drive = None
    if mj_model is None:
        h = timestep_for(trajectory.dt, model.timestep)
        m = (model if h == model.timestep else model.with_timestep(h)).compile(mode)
    else:
        m = mj_model
    # the plant: the controller's model (m) unless the arm's mass differs from the model's
    mass = drive.arm_mass if mode == "pneumatic" and drive is not None else 1.0
    plant = m if mass == 1.0 else _heavier(model, mass).with_timestep(m.opt.timestep).compile(mode)
    if control_period is None:
        control_period = control_period_for(trajectory.dt, m.opt.timestep)
    start = time.perf_counter()
    ref = sample_reference(trajectory, m.opt.timestep)
    share = drive.feedforward if drive is not None else 1.0
    if drive is not None and not feedforward:
        drive = replace(drive, feedforward=0.0)  # what is recorded: no feed-forward at all
    tau_model = feedforward_torque(model, m, trajectory, ref) if feedforward else None
    tau_ff = tau_model if tau_model is None or share == 1.0 else share * tau_model
    d = mujoco.MjData(plant)
    d.qpos[:] = ref.q[0]
    d.qvel[:] = ref.qd[0]
    t_max = model.torque_limits
    hold = None  # the torque that holds the plant in the first posture [N m]
    if mode == "pneumatic" and tau_model is not None:
        hold = tau_model[0] if plant is m else _holding_torque(model, plant, trajectory, ref)
        d.act[:] = np.clip(hold / t_max, -1.0, 1.0)  # the drives hold the first posture
    mujoco.mj_forward(plant, d)

    if mode == "pneumatic":
        design = drive or DriveSettings()  # valves that differ by joint: the default gains
        if gains is None:
            gains = design_gains(model, bandwidth_hz=np.array(design.bandwidths),
                                 damping_ratio=design.damping_ratio, mj_model=m)  # fmt: skip
        integral = None
        if hold is not None and tau_model is not None and (share != 1.0 or plant is not m):
            # the integrator holds what the feed-forward lacks at the start (the arm at rest)
            integral = ((hold - share * tau_model[0]) / gains.ki).tolist()
        pneumatic = PneumaticController(
            model, ref, tau_ff, gains, mj_model=m, control_period=control_period,
            integral=integral, delay=round(design.valve_delay / control_period),
        )  # fmt: skip
        if design.sensor_noise:
            rng = np.random.default_rng(int(design.noise_seed))
            pneumatic.noise = rng.normal(0.0, design.sensor_noise,
                                          (pneumatic.updates, N_JOINTS)).tolist()  # fmt: skip
        log = pneumatic.run(plant, d)
        sat = log.saturated
    else:
        log = ServoController(model, ref, tau_ff, mj_model=m).run(m, d)
        sat = np.abs(log.torque) > t_max  # the torque would saturate the pneumatic drive
    wall = time.perf_counter() - start
    warnings = _warnings(d)
    per_sample = round(trajectory.dt / log.period)  # log records per plan sample
    q_exec = log.q[::per_sample]
    executed = Trajectory(trajectory.dt, np.nan_to_num(q_exec) if warnings else q_exec)
    result = execution_result(mode, trajectory, executed, model, log.period, per_sample, log.qd,
                     log.torque, sat, wall, warnings)  # fmt: skip
    return replace(result, timestep=float(m.opt.timestep), control_period=log.period, drive=drive)


def _heavier(model: ExoModel, mass: float) -> ExoModel:
    """The model with the arm's mass (every segment's, with its moments) times ``mass``."""
    arm = model.arm
    return replace(model, subject=replace(arm, body_mass=arm.body_mass * mass))


def _holding_torque(
    model: ExoModel, plant: mujoco.MjModel, trajectory: Trajectory, ref: Reference
) -> NDArray:
    """The plant's torque demand at the plan's first sample [N m], shape (4,)."""
    at_start = inverse_dynamics(plant, trajectory.q[:1], trajectory.qd[:1], trajectory.qdd[:1])
    return with_drive_losses(model, at_start, ref.qd[:1])[0]


def _warnings(d: mujoco.MjData) -> tuple[str, ...]:
    found = []
    for name, kind in mujoco.mjtWarning.__members__.items():
        if name == "mjNWARNING":
            continue
        count = d.warning[int(kind)].number
        if count:
            found.append(f"{name} x{count}")
    return tuple(found)


def execution_result(
    mode: str,
    planned: Trajectory,
    executed: Trajectory,
    model: ExoModel,
    h: float,
    n_sub: int,
    vel: NDArray,
    force: NDArray,
    sat: NDArray,
    wall: float,
    warnings: tuple[str, ...],
) -> ReplayResult:
    """The metrics of an executed motion, from logs at period h [s] (MuJoCo replay or robot link).

    Args:
        mode: how it was executed (``pneumatic``, ``servo``, ``link``).
        planned: the plan.
        executed: the executed angles on the plan's grid.
        model: the robot model (range of motion, V_max, torque limits).
        h: log period [s].
        n_sub: log records per plan sample.
        vel: joint velocities [rad/s], shape (M, 4), M = (N - 1) * n_sub + 1.
        force: drive torques [N m], shape (M, 4).
        sat: drive saturated, shape (M, 4).
        wall: wall time of the execution [s].
        warnings: simulator warnings.
    """
    from trajbench.checks import limit_violation_masks
    from trajbench.metrics.kinematics import standard_deviations

    error = executed.q - planned.q
    power = force * vel
    metrics: dict[str, NDArray] = {
        "rms_err": np.sqrt(np.mean(error**2, axis=0)),
        "max_err": np.abs(error).max(axis=0),
    }
    metrics.update(standard_deviations(executed))
    # the tracking error e = q_exec - q_plan as a motion of its own: its SDs and its derivatives'
    metrics.update(
        {f"err_{k}": v for k, v in standard_deviations(Trajectory(planned.dt, error)).items()}
    )
    masks = limit_violation_masks(executed, model.rom)
    metrics.update(
        {
            "peak_torque": np.abs(force).max(axis=0),
            "peak_power": np.abs(power).max(axis=0),
            "energy": np.abs(power[:-1]).sum(axis=0) * h,
            "saturated_time": sat[:-1].sum(axis=0) * h,
            "rom_violations": masks["q"].sum(axis=0).astype(float),
            "speed_violations": masks["qd"].sum(axis=0).astype(float),
        }
    )
    totals = {
        "rms_err": float(np.sqrt(np.mean(error**2))),
        "max_err": float(np.abs(error).max()),
        "energy": float(metrics["energy"].sum()),
        "saturated_time": float(sat[:-1].any(axis=1).sum() * h),  # any drive saturated
        "rom_violations": float(masks["q"].sum()),  # joint-samples, as metrics' limit_violations
        "speed_violations": float(masks["qd"].sum()),
    }
    grid = slice(None, None, n_sub)
    result = ReplayResult(
        mode=mode,
        planned=planned,
        executed=executed,
        error=error,
        torque=force[grid],
        power=power[grid],
        saturated=sat[grid],
        metrics=metrics,
        totals=totals,
        timestep=h,
        wall_time_s=wall,
        warnings=warnings,
    )
    return result
