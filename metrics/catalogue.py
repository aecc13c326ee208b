"""The catalogue of every metric trajbench stores: name, unit, direction, gate tolerance, label.

One entry a metric name. Scoring (:mod:`trajbench.metrics.score`), the store, the export, the
regression gate, the report's tables and the run summary all read their names, units, labels and
tolerances from here; :class:`MetricRow`, the one row type of a metric value, refuses a name that
is not in it. Equations: ``docs/metrics.md`` (plan metrics), ``docs/validation.md`` (``exec_*``)
and ``docs/link.md`` (``link_*``, ``myo_*`` in ``docs/validation.md`` §9).

Metrics are stored in SI units with angles in radians. ``angle_power`` says how a value converts
to degrees: it is multiplied by ``(180 / pi) ** angle_power`` (1 for rad, rad/s, ...; 2 for the
jerk cost's rad^2/s^5; 0 for anything without an angle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

from trajbench.errors import InputError
from trajbench.types import N_JOINTS

LOWER: Final = "lower"
HIGHER: Final = "higher"
NONE: Final = "none"
DIRECTIONS: tuple[str, ...] = (LOWER, HIGHER, NONE)

ROWS: tuple[str, ...] = ("joints", "all", "joints+all")
"""Which rows a metric has: per joint, one ``all`` row, or both."""
SOURCES: tuple[str, ...] = ("plan", "execution", "link", "musculoskeletal")
"""What a metric measures: the planned trajectory, an executed motion (MuJoCo or the link), the
link itself, or what the plan does to the arm's muscles and joints (the myoArm replay)."""

KINEMATIC_SOURCES: tuple[str, ...] = ("myoarm",)
"""Stored sources that replay the plan itself rather than execute it (no executed motion, no
tracking error): the musculoskeletal replay on myoArm."""

JOINT_LABELS: tuple[str, ...] = (*(str(j + 1) for j in range(N_JOINTS)), "all")
"""Joint labels of metric rows: ``"1".."4"`` (J1..J4) and ``"all"``."""

RAD_TO_DEG: Final = 180.0 / math.pi


@dataclass(frozen=True)
class Tolerance:
    """How far a metric's mean may move before the regression gate counts it as a change.

    Attributes:
        rel: relative tolerance (of the baseline's magnitude).
        abs: absolute tolerance, in the metric's SI unit.
        better: ``lower`` or ``higher`` (the direction of an improvement), or ``none`` (any
            change beyond tolerance is a regression).
    """

    rel: float
    abs: float
    better: str

    def __post_init__(self) -> None:
        if self.better not in DIRECTIONS:
            raise InputError(
                f"better must be lower, higher or none, got {self.better!r}",
                field="better",
                value=self.better,
            )
        if not (self.rel >= 0 and self.abs >= 0):
            raise InputError(
                "tolerances must be >= 0", field="tolerance", value=(self.rel, self.abs)
            )

    def bound(self, old: float) -> float:
        """The largest allowed |new - old|."""
        return self.abs + self.rel * abs(old)


UNITS: tuple[str, ...] = ("rad", "deg")
"""Display units of angles: SI radians, or degrees."""


def check_units(units: str) -> str:
    """``units`` if it is ``rad`` or ``deg``.

    Raises:
        InputError: for other units.
    """
    if units not in UNITS:
        raise InputError(f"units must be 'rad' or 'deg', got {units!r}", field="units", value=units)
    return units


class _Displayed:
    """Display in radians or degrees of something with a ``label``, an SI ``unit`` and the power
    of radians in it (``angle_power``)."""

    label: str
    unit: str
    angle_power: int

    def display(self, units: str = "rad") -> tuple[float, str]:
        """The factor and unit to show values in: ``units`` is ``rad`` (SI) or ``deg``.

        Raises:
            InputError: for other units.
        """
        check_units(units)
        if units == "rad" or self.angle_power == 0:
            return 1.0, self.unit
        return RAD_TO_DEG**self.angle_power, self.unit.replace("rad", "deg")

    def labelled(self, units: str = "rad") -> str:
        """``label [unit]`` in the given units (no brackets for a dimensionless value)."""
        unit = self.display(units)[1]
        return self.label if unit == "1" else f"{self.label} [{unit}]"


@dataclass(frozen=True)
class MetricSpec(_Displayed):
    """One metric.

    Attributes:
        name: the stored name.
        unit: its SI unit (``"1"``: dimensionless; ``"samples"``, ``"packets"``: counts).
        tolerance: the regression gate's tolerance, with the direction of an improvement.
        label: a short display label, without unit.
        source: ``plan``, ``execution`` or ``link`` (see :data:`SOURCES`).
        rows: ``joints`` (rows ``"1".."4"``), ``all`` (one whole-motion row) or both.
        all_row: what the ``"all"`` row means, when it has one.
        angle_power: the power of radians in ``unit`` (0, 1 or 2), for conversion to degrees.
        note: one sentence on what the metric measures, for the notes under report tables
            (empty when the label says it all).
    """

    name: str
    unit: str
    tolerance: Tolerance
    label: str
    source: str = "plan"
    rows: str = "joints"
    all_row: str = ""
    angle_power: int = 0
    note: str = ""

    def __post_init__(self) -> None:
        if self.rows not in ROWS:
            raise InputError(f"rows must be one of {ROWS}, got {self.rows!r}", field="rows")
        if self.source not in SOURCES:
            raise InputError(
                f"source must be one of {SOURCES}, got {self.source!r}", field="source"
            )

    @property
    def better(self) -> str:
        """The direction of an improvement: ``lower``, ``higher`` or ``none``."""
        return self.tolerance.better


def _spec(
    name: str,
    unit: str,
    tol: tuple[float, float, str],
    label: str,
    *,
    source: str = "plan",
    rows: str = "joints",
    all_row: str = "",
    note: str = "",
) -> MetricSpec:
    return MetricSpec(name, unit, Tolerance(*tol), label, source, rows, all_row, _power(unit), note)


def _power(unit: str) -> int:
    """The power of radians in an SI unit (``rad^2/s^5``: 2)."""
    return 2 if unit.startswith("rad^2") else int(unit.startswith("rad"))


_PLAN: tuple[MetricSpec, ...] = (
    # Tables 2/3 standard deviations and peaks: lower is smoother (the paper's claims are falls).
    _spec("std_q", "rad", (0.02, 1e-4, LOWER), "angle SD"),
    _spec("std_qd", "rad/s", (0.05, 1e-4, LOWER), "velocity SD"),
    _spec("std_qdd", "rad/s^2", (0.05, 1e-3, LOWER), "acceleration SD"),
    _spec("std_jerk", "rad/s^3", (0.05, 1e-2, LOWER), "jerk SD"),
    _spec("peak_qd", "rad/s", (0.05, 1e-4, LOWER), "peak velocity"),
    _spec("peak_qdd", "rad/s^2", (0.05, 1e-3, LOWER), "peak acceleration"),
    _spec("peak_jerk", "rad/s^3", (0.05, 1e-2, LOWER), "peak jerk"),
    _spec("jerk_cost", "rad^2/s^5", (0.05, 1e-3, LOWER), "jerk cost",
          rows="joints+all", all_row="sum over the joints",
          note="Jerk cost: the integral of the squared jerk; it grows with the amplitude squared"
          " and with 1/T^5, so a plan of the same path in less time costs far more."),
    _spec("limit_violations", "samples", (0.0, 0.5, LOWER), "limit violations",
          rows="joints+all", all_row="sum over the joints (joint-samples in violation)"),
    # Tracking: larger error is worse.
    _spec("rmse_keypoints", "rad", (0.10, 1e-4, LOWER), "keypoint RMSE",
          rows="joints+all", all_row="RMSE over all K x 4 keypoint errors"),
    _spec("max_err_keypoints", "rad", (0.10, 1e-4, LOWER), "keypoint max error",
          rows="joints+all", all_row="largest keypoint error over all joints"),
    _spec("rmse_reference", "rad", (0.05, 1e-4, LOWER), "RMSE to Q_ref",
          rows="joints+all", all_row="RMSE over all N x 4 samples"),
    # Smoothness: closer to 0 (less negative) is smoother.
    _spec("sparc", "1", (0.02, 0.02, HIGHER), "SPARC",
          rows="joints+all", all_row="SPARC of the joint-space speed ||qd||",
          note="SPARC: the arc length of the speed's normalised spectrum (closer to 0 is"
          " smoother); it ignores amplitude and duration and rates only the speed profile's"
          " shape, so a fast single-bump plan scores smooth whatever its jerk."),
    _spec("ldlj", "1", (0.02, 0.05, HIGHER), "LDLJ", rows="joints+all",
          all_row="LDLJ of the joint velocity vector qd (peak ||qd||, jerk ||d^2 qd/dt^2||)",
          note="LDLJ: minus the log of the jerk integral scaled by duration^3 / peak speed^2"
          " (closer to 0 is smoother); dimensionless, so it too does not grow with speed."),
    # The plan's duration should not move at all (keypoint timing is the human's).
    _spec("duration", "s", (0.01, 0.02, NONE), "duration",
          rows="all", all_row="the trajectory's duration (N - 1) dt"),
    # Wall time on a shared 2-core machine: generous, only gross slow-downs fail.
    _spec("plan_time", "s", (3.0, 1.0, LOWER), "plan time",
          rows="all", all_row="wall time of the plan call"),
    _spec("rmse_recorded", "rad", (0.05, 1e-4, LOWER), "RMSE to recorded",
          rows="joints+all", all_row="RMSE over all M x 4 recorded samples"),
    # Added after scoring, from the minimum-jerk optimum of the same problem (docs/metrics.md).
    _spec("jerk_cost_ratio", "1", (0.05, 0.01, LOWER), "jerk cost / eq. 14 optimum",
          rows="all", all_row="the plan's jerk cost over the rest-to-rest (eq. 14) optimum",
          note="Jerk cost / eq. 14 optimum: over the least jerk cost of the same keypoints,"
          " times, tolerance and duration with velocity and acceleration zero at both ends;"
          " 1 is that optimum, and a plan whose end accelerations are not zero can score"
          " below 1."),
    _spec("jerk_cost_ratio_free_end", "1", (0.05, 0.01, LOWER), "jerk cost / free-end bound",
          rows="all", all_row="the plan's jerk cost over the free-end-acceleration optimum",
          note="Jerk cost / free-end bound: over the same optimum with the end accelerations"
          " free, a certified lower bound of every plan at rest at both ends, so it is >= 1"
          " and 1 means no plan of the problem has less jerk."),
)  # fmt: skip

_SETTING = (1e-9, 0.0, NONE)
"""Tolerance of a recorded setting: any change beyond rounding counts."""

_EXECUTION: tuple[MetricSpec, ...] = tuple(
    _spec(name, unit, tol, label, source="execution", rows=rows, all_row=all_row)
    for name, unit, tol, label, rows, all_row in (
        ("exec_rms_err", "rad", (0.10, 1e-5, LOWER), "tracking RMS error", "joints+all",
         "RMS over all N x 4 errors"),
        ("exec_max_err", "rad", (0.10, 1e-5, LOWER), "tracking max error", "joints+all",
         "largest error over all joints"),
        ("exec_std_q", "rad", (0.02, 1e-4, LOWER), "executed angle SD", "joints", ""),
        ("exec_std_qd", "rad/s", (0.05, 1e-4, LOWER), "executed velocity SD", "joints", ""),
        ("exec_std_qdd", "rad/s^2", (0.05, 1e-3, LOWER), "executed acceleration SD", "joints",
         ""),
        ("exec_std_jerk", "rad/s^3", (0.05, 1e-2, LOWER), "executed jerk SD", "joints", ""),
        ("exec_err_std_q", "rad", (0.10, 1e-5, LOWER), "tracking-error SD", "joints", ""),
        ("exec_err_std_qd", "rad/s", (0.10, 1e-4, LOWER), "tracking-error velocity SD",
         "joints", ""),
        ("exec_err_std_qdd", "rad/s^2", (0.10, 1e-3, LOWER), "tracking-error acceleration SD",
         "joints", ""),
        ("exec_err_std_jerk", "rad/s^3", (0.10, 1e-2, LOWER), "tracking-error jerk SD",
         "joints", ""),
        ("exec_peak_torque", "N m", (0.05, 1e-3, LOWER), "peak drive torque", "joints", ""),
        ("exec_peak_power", "W", (0.05, 1e-3, LOWER), "peak drive power", "joints", ""),
        ("exec_energy", "J", (0.05, 1e-3, LOWER), "drive energy", "joints+all",
         "sum over the joints"),
        ("exec_saturated_time", "s", (0.0, 5e-3, LOWER), "time saturated", "joints+all",
         "time with any drive saturated"),
        ("exec_rom_violations", "samples", (0.0, 0.5, LOWER), "range-of-motion violations",
         "joints+all", "sum over the joints (joint-samples)"),
        ("exec_speed_violations", "samples", (0.0, 0.5, LOWER), "V_max violations",
         "joints+all", "sum over the joints (joint-samples)"),
        ("exec_ok", "1", (0.0, 0.01, HIGHER), "executed without fault", "all",
         "1 when the execution raised no warning, refusal or watchdog trip"),
    )
)  # fmt: skip

# The drive settings a pneumatic MuJoCo replay ran with (trajbench.validate.drive), one row each:
# any change counts, since every executed metric depends on them.
_DRIVE_SETTINGS = (
    ("valve_time_constant", "s", "valve lag", "the valves' pressure time constant"),
    ("supply_pressure", "Pa", "supply pressure", "the supply gauge pressure"),
    ("deadband", "1", "valve deadband", "the valves' spool overlap"),
    ("conductance", "m^3/(s Pa)", "valve conductance", "the valves' port conductance"),
    ("bandwidth", "Hz", "PID bandwidth", "the closed-loop bandwidth the gains are set for"),
    ("damping_ratio", "1", "PID damping ratio", "the damping ratio the gains are set for"),
    ("feedforward", "1", "feed-forward share", "the share of the model feed-forward applied"),
    *(
        (f"bandwidth_j{j}", "Hz", f"J{j} loop bandwidth", f"J{j}'s loop bandwidth (0: the PID's)")
        for j in range(1, 5)
    ),
    ("valve_delay", "s", "valve dead time", "the dead time between controller and valves"),
    ("arm_mass", "1", "arm mass factor", "the plant's arm mass over the controller model's"),
    ("sensor_noise", "rad", "angle sensor noise", "the SD of the noise on the measured angles"),
    ("noise_seed", "1", "sensor noise seed", "the seed of the sensor noise"),
)
_EXECUTION += tuple(
    _spec(f"exec_drive_{key}", unit, _SETTING, f"drive: {label}", source="execution", rows="all",
          all_row=what)
    for key, unit, label, what in _DRIVE_SETTINGS
)  # fmt: skip

MYO_ELBOW_FLEXORS: tuple[str, ...] = ("BIClong", "BICshort", "BRA", "BRD")
"""myoArm's elbow flexors: biceps (long, short head), brachialis, brachioradialis."""
MYO_SHOULDER_MUSCLES: tuple[str, ...] = (
    "DELT1", "DELT2", "DELT3", "PECM1", "PECM2", "LAT2", "TMAJ", "SUBSC", "INFSP", "SUPSP",
)  # fmt: skip
"""myoArm's main shoulder muscles: the deltoid's three heads, pectoralis major (clavicular,
sternal), latissimus dorsi (middle part), teres major and three rotator-cuff muscles."""
MYO_MUSCLE_GROUPS: dict[str, tuple[str, ...]] = {
    "elbow_flexors": MYO_ELBOW_FLEXORS,
    "shoulder": MYO_SHOULDER_MUSCLES,
}
"""The muscle groups the musculoskeletal replay summarises (``myo_*_GROUP`` metrics)."""
MYO_GROUP_NAMES: dict[str, str] = {"elbow_flexors": "elbow flexors", "shoulder": "shoulder muscles"}
"""Each muscle group's name in labels and figures."""

_MYO_VEL = (0.05, 1e-4, LOWER)  # [m/s]: a slower stretch is gentler (spasticity is
# a velocity-dependent resistance to stretch)


def _myo(name: str, unit: str, tol: tuple[float, float, str], label: str, rows: str,
         all_row: str, note: str = "") -> MetricSpec:  # fmt: skip
    return _spec(name, unit, tol, label, source="musculoskeletal", rows=rows, all_row=all_row,
                 note=note)  # fmt: skip


_MYOARM: tuple[MetricSpec, ...] = (
    *(_myo(f"myo_peak_stretch_vel_{g}", "m/s", _MYO_VEL, f"peak stretch velocity, {w}", "all",
           f"the largest lengthening velocity of any of {', '.join(MYO_MUSCLE_GROUPS[g])}",
           "Stretch velocity: the rate of lengthening of a muscle-tendon unit on myoArm (its"
           " shortening counts as 0); spastic muscles resist fast stretch.")
      for g, w in MYO_GROUP_NAMES.items()),
    *(_myo(f"myo_rms_stretch_vel_{g}", "m/s", _MYO_VEL, f"RMS stretch velocity, {w}", "all",
           "RMS over the group's muscles of each muscle's RMS lengthening velocity")
      for g, w in MYO_GROUP_NAMES.items()),
    *(m for muscle in (*MYO_ELBOW_FLEXORS, *MYO_SHOULDER_MUSCLES) for m in (
        _myo(f"myo_peak_stretch_vel_{muscle}", "m/s", _MYO_VEL, f"{muscle} peak stretch velocity",
             "all", "the largest lengthening velocity over the motion"),
        _myo(f"myo_rms_stretch_vel_{muscle}", "m/s", _MYO_VEL, f"{muscle} RMS stretch velocity",
             "all", "RMS over the motion of the lengthening velocity (shortening as 0)"),
        _myo(f"myo_max_length_{muscle}", "m", (0.01, 1e-4, NONE), f"{muscle} longest length",
             "all", "the muscle-tendon unit's largest length over the motion"),
    )),
    _myo("myo_peak_torque", "N m", (0.05, 1e-3, LOWER), "peak human joint torque", "joints", "",
         "Human joint torque: inverse dynamics of the arm on myoArm about the plan's joints (what"
         " the muscles and the robot together must supply)."),
    _myo("myo_rms_torque", "N m", (0.05, 1e-3, LOWER), "RMS human joint torque", "joints", ""),
    _myo("myo_uncomfortable_time", "s", (0.0, 5e-3, LOWER), "time beyond comfortable range",
         "joints+all", "time with any joint beyond its comfortable range",
         "Comfortable ranges: upper-arm elevation up to 60 deg (ISO 11226), elbow flexion"
         " 60-100 deg (RULA), forearm rotation within +-45 deg; J1 has none."),
    _myo("myo_outside_range_time", "s", (0.0, 5e-3, LOWER), "time outside myoArm's ranges",
         "joints+all", "the longest time any mapped joint spent outside myoArm's range"),
    _myo("myo_ok", "1", (0.0, 0.01, HIGHER), "inside myoArm's ranges", "all",
         "1 when every mapped posture is inside myoArm's joint ranges"),
)  # fmt: skip

_LINK_TIMING = (1.0, 1.0, LOWER)  # [ms]: real-time figures vary with the machine's load
_LINK_COUNT = (0.0, 0.5, LOWER)
_LINK: tuple[MetricSpec, ...] = tuple(
    _spec(name, unit, tol, label, source="link", rows="all", all_row=label)
    for name, unit, tol, label in (
        ("link_rate_hz", "Hz", (0.0, 1e-9, NONE), "setpoint rate asked"),
        ("link_achieved_rate_hz", "Hz", (0.01, 0.0, NONE), "setpoint rate achieved"),
        ("link_sent", "packets", (0.0, 0.5, NONE), "setpoints sent"),
        ("link_acked", "packets", (0.0, 0.5, HIGHER), "setpoints answered"),
        ("link_lost", "packets", _LINK_COUNT, "setpoints lost"),
        ("link_loss_rate", "1", (0.0, 1e-3, LOWER), "setpoint loss rate"),
        ("link_lost_up", "packets", _LINK_COUNT, "setpoints lost to the robot"),
        ("link_loss_up_rate", "1", (0.0, 1e-3, LOWER), "loss rate to the robot"),
        ("link_lost_down", "packets", _LINK_COUNT, "states lost from the robot"),
        ("link_loss_down_rate", "1", (0.0, 1e-3, LOWER), "loss rate from the robot"),
        ("link_late", "packets", _LINK_COUNT, "setpoints late"),
        ("link_rtt_over_period", "packets", _LINK_COUNT, "answers slower than a period"),
        ("link_rtt_p50_ms", "ms", _LINK_TIMING, "round trip p50"),
        ("link_rtt_p99_ms", "ms", _LINK_TIMING, "round trip p99"),
        ("link_rtt_max_ms", "ms", _LINK_TIMING, "round trip max"),
        ("link_jitter_ms", "ms", _LINK_TIMING, "send-interval jitter"),
        ("link_send_late_p50_ms", "ms", _LINK_TIMING, "send lateness p50"),
        ("link_send_late_p99_ms", "ms", _LINK_TIMING, "send lateness p99"),
        ("link_rejected", "packets", _LINK_COUNT, "packets the robot rejected"),
        ("link_refused", "packets", _LINK_COUNT, "setpoints refused"),
        ("link_watchdog", "trips", _LINK_COUNT, "watchdog trips"),
        ("link_rx_malformed", "packets", _LINK_COUNT, "malformed packets at the robot"),
        ("link_rx_bad_auth", "packets", _LINK_COUNT, "packets failing authentication"),
        ("link_rx_replayed", "packets", _LINK_COUNT, "replayed or stale packets"),
        ("link_client_invalid", "packets", _LINK_COUNT, "invalid packets at the client"),
    )
)


@dataclass(frozen=True)
class Quantity(_Displayed):
    """A plotted quantity of a motion (not a stored metric), with its label and SI unit.

    Attributes:
        name: its key (``q``, ``qd``, ``qdd``, ``qddd``, ``tracking_error``).
        label: the axis label, without unit.
        unit: the SI unit.
        angle_power: the power of radians in ``unit``.
    """

    name: str
    label: str
    unit: str
    angle_power: int


QUANTITIES: dict[str, Quantity] = {
    q.name: q
    for q in (
        Quantity(name, label, unit, _power(unit))
        for name, label, unit in (
            ("q", "angle", "rad"),
            ("qd", "velocity", "rad/s"),
            ("qdd", "acceleration", "rad/s^2"),
            ("qddd", "jerk", "rad/s^3"),
            ("tracking_error", "tracking error", "rad"),
        )
    )
}
"""Quantities of a motion the figures plot, by name (derivatives of the joint angles in order)."""


CATALOGUE: dict[str, MetricSpec] = {m.name: m for m in (*_PLAN, *_EXECUTION, *_LINK, *_MYOARM)}
"""Every stored metric by name, plan metrics first in report order."""

PLAN_METRICS: tuple[str, ...] = tuple(m.name for m in _PLAN)
"""Metrics of a planned trajectory, in report order."""


def spec(name: str) -> MetricSpec:
    """The catalogue entry of a metric; ``SOURCE:NAME`` (the export's form) is read as NAME.

    Raises:
        InputError: for a name not in the catalogue (the message suggests the nearest).
    """
    import difflib

    base = name.split(":", 1)[-1]
    if base not in CATALOGUE:
        near = difflib.get_close_matches(base, list(CATALOGUE), n=3)
        hint = f"; did you mean {', '.join(near)}?" if near else ""
        raise InputError(f"unknown metric {name!r}{hint}", field="metric", value=name)
    return CATALOGUE[base]


def gate_tolerances() -> dict[str, Tolerance]:
    """The regression gate's tolerance of every metric, by name."""
    return {name: m.tolerance for name, m in CATALOGUE.items()}


@dataclass(frozen=True)
class MetricRow:
    """One metric value: of a plan, an executed motion or the link (which one is the store's
    ``source``).

    Attributes:
        joint: ``"1".."4"`` or ``"all"``.
        name: a name in :data:`CATALOGUE`.
        value: the value, in the catalogue's unit; NaN when undefined.
    """

    joint: str
    name: str
    value: float

    def __post_init__(self) -> None:
        if self.joint not in JOINT_LABELS:
            raise InputError(
                f"joint must be one of {list(JOINT_LABELS)}, got {self.joint!r}", field="joint"
            )
        rows = spec(self.name).rows
        if (self.joint == "all") != (rows == "all") and rows != "joints+all":
            wanted = "'all'" if rows == "all" else "'1'..'4'"
            raise InputError(
                f"metric {self.name!r} has rows {wanted}, got joint {self.joint!r}",
                field="joint",
                value=self.joint,
            )
        object.__setattr__(self, "value", float(self.value))
