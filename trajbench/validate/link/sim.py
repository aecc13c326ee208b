"""The simulated robot behind the link: the MuJoCo model and pneumatic drives, one period at a time.

:class:`SimRobot` is the validation's pneumatic replay cut into stream periods: per period it
takes the reference (a :class:`~trajbench.validate.link.segments.Segment` at the physics steps),
builds the same feed-forward (``mj_inverse`` at the period's end, linearly interpolated from
where the previous period's ended, plus the drives' flow loss and seal friction) and runs the same
:class:`~trajbench.validate.controller.PneumaticController` loop (gains from
:func:`~trajbench.validate.controller.design_gains`, lag inverse, deadband inverse, anti-windup),
carrying the error integral from one period to the next. Nothing of the control law is
re-implemented here.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from trajbench.errors import InputError
from trajbench.types import JOINT_NAMES, N_JOINTS
from trajbench.validate.controller import (
    PIDGains,
    PneumaticController,
    Reference,
    control_period_for,
    design_gains,
    inverse_dynamics,
    substeps_for,
    timestep_for,
    with_drive_losses,
)
from trajbench.validate.mujoco_model import ExoModel, nominal_posture

DIVERGENCE_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQPOS,
)
"""The MuJoCo warnings that mean the simulation diverged (checked every period: reading all of
``MjData.warning`` costs more than the physics)."""


@dataclass(frozen=True)
class PeriodResult:
    """The robot at the end of one period.

    Attributes:
        q: joint angles [rad], shape (4,).
        qd: joint velocities [rad/s], shape (4,).
        torque: drive torques in the last control step [N m], shape (4,).
        saturated: per joint, whether the drive saturated during the period, shape (4,).
        warning: True when MuJoCo has raised a warning (the simulation diverged).
    """

    q: NDArray
    qd: NDArray
    torque: NDArray
    saturated: NDArray
    warning: bool


class SimRobot:
    """The MuJoCo exoskeleton with pneumatic drives, advanced one stream period at a time.

    Args:
        model: the model definition (its limits are the range of motion the server enforces).
        period: stream period [s]; the physics timestep is the model's, or the nearest one that
            divides the period (:func:`~trajbench.validate.controller.timestep_for`).
        home: the posture the robot starts in, holding it [rad], shape (4,); None is mid range
            of motion (:func:`~trajbench.validate.mujoco_model.nominal_posture`).
        gains: feedback gains; None designs them (:func:`design_gains`).

    Raises:
        InputError: ``home`` outside the range of motion.
    """

    def __init__(
        self,
        model: ExoModel,
        period: float,
        *,
        home: NDArray | None = None,
        gains: PIDGains | None = None,
    ) -> None:
        h = timestep_for(period, model.timestep)
        self.model = model if h == model.timestep else model.with_timestep(h)
        self.period = float(period)
        self.mj_model = self.model.compile("pneumatic")
        self.data = mujoco.MjData(self.mj_model)
        self._scratch = mujoco.MjData(self.mj_model)
        self.timestep = float(self.mj_model.opt.timestep)
        self.substeps = substeps_for(self.period, self.timestep)
        self.control_period = control_period_for(self.period, self.timestep)
        self.gains = gains or design_gains(self.model, mj_model=self.mj_model)
        self.tau = np.arange(self.substeps + 1) * self.timestep
        """Times of the physics steps within a period [s], shape (M,)."""
        self._integral = [0.0] * N_JOINTS
        self._torque_limits = self.model.torque_limits
        rom = self.model.rom
        home = nominal_posture(self.model) if home is None else np.asarray(home, dtype=float)
        for j, joint in enumerate(JOINT_NAMES):
            if not rom.q_min[j] <= home[j] <= rom.q_max[j]:
                raise InputError(
                    f"home posture {np.rad2deg(home[j]):.2f} deg is outside the range of motion "
                    f"[{np.rad2deg(rom.q_min[j]):.1f}, {np.rad2deg(rom.q_max[j]):.1f}] deg",
                    field="home",
                    joint=joint,
                    value=float(home[j]),
                )
        self.home = home
        d = self.data
        d.qpos[:] = home
        d.qvel[:] = 0.0
        zero = np.zeros((1, N_JOINTS))
        self._tau_end = self._rigid_body_torque(home[None], zero, zero)[0]
        d.act[:] = np.clip(self._tau_end / self._torque_limits, -1.0, 1.0)  # the drives hold it
        mujoco.mj_forward(self.mj_model, d)
        self.last = PeriodResult(
            d.qpos.copy(), d.qvel.copy(), d.actuator_force.copy(), np.zeros(N_JOINTS, bool), False
        )

    def _rigid_body_torque(self, q: NDArray, qd: NDArray, qdd: NDArray) -> NDArray:
        return inverse_dynamics(self.mj_model, q, qd, qdd, data=self._scratch)

    def advance(self, q_ref: NDArray, qd_ref: NDArray, qdd_end: NDArray) -> PeriodResult:
        """Run the controller and the physics over one period of reference.

        The rigid-body feed-forward is ``mj_inverse`` at the period's end (the reference's q, qd
        and ``qdd_end``), linearly interpolated from where the previous period's ended (the
        holding torque at the start): continuous from one period to the next, as the replay's
        is from one plan sample to the next. Evaluating it afresh at each period's start with
        that segment's own acceleration instead makes it jump at every boundary, where the
        pressure-lag inverse cannot follow: it tracked a 2 s plan 5 times worse.

        Args:
            q_ref: reference joint angles at the physics steps [rad], shape (M, 4).
            qd_ref: reference joint velocities [rad/s], shape (M, 4).
            qdd_end: reference joint accelerations at the end [rad/s^2], shape (4,).

        Returns:
            The robot at the end of the period (also kept as :attr:`last`).
        """
        start = self._tau_end
        end = self._rigid_body_torque(q_ref[-1:], qd_ref[-1:], qdd_end[None])[0]
        self._tau_end = end
        s = (self.tau / self.period)[:, None]
        tau_ff = with_drive_losses(self.model, start + s * (end - start), qd_ref)
        ref = Reference(self.tau, q_ref, qd_ref, self.substeps)
        controller = PneumaticController(
            self.model,
            ref,
            tau_ff,
            self.gains,
            mj_model=self.mj_model,
            control_period=self.control_period,
            integral=self._integral,
        )
        log = controller.run(self.mj_model, self.data)
        warning = any(self.data.warning[w].number for w in DIVERGENCE_WARNINGS)
        self.last = PeriodResult(
            log.q[-1],
            log.qd[-1],
            log.torque[-1],
            np.asarray(log.saturated[:-1].any(axis=0)),
            warning,
        )
        return self.last
