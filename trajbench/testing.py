"""The planner contract: the checks every registered planner is held to, runnable by anyone.

The project's own test (``tests/planners/test_contract.py``) runs these checks over every
registered planner; ``trajbench check-planner ID`` runs them on one installed planner and prints
each check's pass or fail; a plug-in's own tests call :func:`assert_planner_contract` (or
parametrise over :data:`CONTRACT_CHECKS` with :func:`run_check`). One implementation for all
three, modelled on Gymnasium's ``env_checker`` and SB3's determinism test.

Each check plans the synthetic drinking-like keypoints of :func:`drinking_like_keypoints` under
the default robot profile's limits (:func:`trajbench.robot.load_profile`) with a fixed seed:

- ``plans``: status OK, the planner's ``dt``, no NaN, the keypoints' duration when the planner
  says it keeps it, every keypoint within ``keypoint_tolerance``, the limits it claims
  (``enforced_limits``), a positive plan time;
- ``deterministic``: two instances given the same seed plan the same samples;
- ``hopeless-limits``: limits 1000 times too tight give a status (with a message), not an
  exception, and only a planner that claims no derivative limit may still succeed;
- ``too-few-keypoints``: two keypoints give OK or ``invalid_input`` naming ``min_keypoints``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from trajbench.checks import describe_limit_violations, keypoint_errors
from trajbench.types import Demonstrations, JointSeries, Keypoints, Limits, Status

if TYPE_CHECKING:
    from trajbench.planners.base import Planner

DRINK_DURATION_S = 6.0
"""Duration of the synthetic drinking-like keypoints [s] (UE-ADL trials last 5.5-7 s)."""

CONTRACT_SEED = 0
"""The seed of every contract check (``deterministic`` plans twice with seed 7)."""

HOPELESS_SCALE = 1e-3
"""Factor on every derivative limit in the ``hopeless-limits`` check."""

PlannerFactory = Callable[[], "Planner"]
"""A zero-argument callable that builds a fresh planner."""


def drinking_like_keypoints(k: int = 20, duration: float = DRINK_DURATION_S) -> Keypoints:
    """K keypoints of a smooth reach-drink-return motion inside the default range of motion.

    Times are the 100 Hz samples nearest to K equidistant points, as the keypoint extractor gives.

    Args:
        k: number of keypoints.
        duration: the motion's duration [s].

    Returns:
        Keypoints with t (K,) [s] and q (K, 4) [rad].
    """
    t = np.round(np.linspace(0.0, duration, k) * 100) / 100
    return Keypoints(t, drinking_angles(t / duration), source="synthetic/drinking")


def drinking_angles(s: np.ndarray, reach: float = 1.0, lean: float = 0.0) -> np.ndarray:
    """Joint angles [rad], shape (N, 4), of the drinking-like motion at phases ``s`` in [0, 1];
    ``reach`` scales the excursion, ``lean`` [deg] shifts the shoulder flexion mid-motion."""
    bump = np.sin(np.pi * s) ** 2  # out to the mouth and back
    return np.deg2rad(
        np.stack(
            [
                -15 - 20 * reach * bump + 5 * np.sin(2 * np.pi * s),  # shoulder horizontal ab/add
                -20 - (25 * reach + lean) * bump,  # shoulder flexion (UE-ADL sign)
                70 + 45 * reach * bump,  # elbow flexion
                -5 - 30 * reach * np.sin(np.pi * s) ** 4,  # forearm pronation
            ],
            axis=-1,
        )
    )


def drinking_like_demonstrations(
    duration: float = DRINK_DURATION_S, n_others: int = 4
) -> Demonstrations:
    """The recordings behind :func:`drinking_like_keypoints`: the trial's own 100 Hz motion
    (its keypoints are samples of it) and ``n_others`` other trials, each with its own reach,
    lean and duration (the other trials of a subject differ a little)."""

    def series(trial: str, dur: float, reach: float, lean: float) -> JointSeries:
        t = np.arange(round(dur * 100) + 1) / 100
        return JointSeries(t, drinking_angles(t / t[-1], reach, lean), source=f"synthetic/{trial}",
                           subject="SYN01", trial=trial, task="synthetic/drinking")  # fmt: skip

    others = tuple(
        series(f"DR{i + 2}", duration * (0.9 + 0.05 * i), 0.9 + 0.06 * i, 4.0 * (i - 1.5))
        for i in range(n_others)
    )
    return Demonstrations(series("DR1", duration, 1.0, 0.0), others, trial="SYN01/DR1")


def _rng(seed: int = CONTRACT_SEED) -> np.random.Generator:
    return np.random.default_rng(seed)


@functools.cache
def _demonstrations() -> Demonstrations:
    """The recordings offered to every plan of the checks (:func:`drinking_like_demonstrations`):
    only a planner that declares them (``planned_from``) sees them."""
    return drinking_like_demonstrations()


def check_plans(make: PlannerFactory, keypoints: Keypoints, limits: Limits) -> list[str]:
    """The ``plans`` check: what is wrong with a plan of reasonable keypoints ([] if nothing)."""
    planner = make()
    result = planner.plan(keypoints, limits, rng=_rng(), demonstrations=_demonstrations())
    if result.status is not Status.OK:
        return [f"status {result.status.value}: {result.message}"]
    traj = result.trajectory
    if traj is None:
        return ["status ok without a trajectory"]
    problems = []
    if traj.dt != planner.dt:
        problems.append(f"dt {traj.dt} differs from the planner's {planner.dt}")
    if not np.isfinite(traj.q).all():
        problems.append("NaN or inf in the trajectory")
    if planner.keeps_duration and abs(traj.duration - keypoints.duration) > planner.dt / 2 + 1e-9:
        problems.append(f"duration {traj.duration:.4f} s, keypoints' {keypoints.duration:.4f} s"
                        " (the planner says keeps_duration)")  # fmt: skip
    err = float(keypoint_errors(traj, keypoints).max())
    if err > planner.keypoint_tolerance + 1e-6:
        problems.append(f"keypoint error {err:.3g} rad > keypoint_tolerance "
                        f"{planner.keypoint_tolerance:.3g} rad")  # fmt: skip
    problems += describe_limit_violations(traj, limits, planner.enforced_limits)
    if not result.plan_time_s > 0:
        problems.append(f"plan time {result.plan_time_s} s is not positive")
    return problems


def check_deterministic(make: PlannerFactory, keypoints: Keypoints, limits: Limits) -> list[str]:
    """The ``deterministic`` check: two fresh planners, seed 7, the same samples."""
    a = make().plan(keypoints, limits, rng=_rng(7), demonstrations=_demonstrations())
    b = make().plan(keypoints, limits, rng=_rng(7), demonstrations=_demonstrations())
    if a.status != b.status:
        return [f"statuses differ: {a.status.value} and {b.status.value}"]
    if a.trajectory is None or b.trajectory is None:
        return [f"no trajectory to compare (status {a.status.value}: {a.message})"]
    if a.trajectory.q.shape != b.trajectory.q.shape or not np.array_equal(
        a.trajectory.q, b.trajectory.q
    ):
        return ["the same seed gave different trajectories"]
    return []


def check_hopeless_limits(make: PlannerFactory, keypoints: Keypoints, limits: Limits) -> list[str]:
    """The ``hopeless-limits`` check: derivative limits x :data:`HOPELESS_SCALE` give a status."""
    planner = make()
    s = HOPELESS_SCALE
    tiny = replace(limits, v_max=limits.v_max * s, v_safe=limits.v_safe * s,
                   a_max=limits.a_max * s, j_max=limits.j_max * s)  # fmt: skip
    result = planner.plan(keypoints, tiny, rng=_rng(), demonstrations=_demonstrations())
    if not isinstance(result.status, Status):
        return [f"plan() returned status {result.status!r}, not a Status"]
    if result.status is Status.OK:
        claimed = sorted(set(planner.enforced_limits) & {"qd", "qdd", "qddd"})
        problems = []
        if claimed:
            problems.append(f"ok under limits {1 / s:g} times too tight although it enforces "
                            f"{', '.join(claimed)}")  # fmt: skip
        if not planner.keeps_duration:
            problems.append("ok under hopeless limits although it does not keep the duration")
        return problems
    return [] if result.message else [f"status {result.status.value} without a message"]


def check_too_few_keypoints(
    make: PlannerFactory, keypoints: Keypoints, limits: Limits
) -> list[str]:
    """The ``too-few-keypoints`` check: two keypoints give ok or ``invalid_input`` that names
    ``min_keypoints`` (``keypoints`` is not used: the check makes its own two)."""
    planner = make()
    q = np.deg2rad(np.array([[-10.0, -20.0, 60.0, 0.0], [-20.0, -30.0, 90.0, -10.0]]))
    kp = Keypoints(np.array([0.0, 1.0]), q)
    result = planner.plan(kp, limits, rng=_rng(), demonstrations=_demonstrations())
    if result.status not in (Status.OK, Status.INVALID_INPUT):
        return [f"status {result.status.value}: {result.message}"]
    if result.status is Status.INVALID_INPUT and str(planner.min_keypoints) not in result.message:
        return [f"invalid_input without naming min_keypoints={planner.min_keypoints}: "
                f"{result.message}"]  # fmt: skip
    return []


def check_demonstrations(make: PlannerFactory, keypoints: Keypoints, limits: Limits) -> list[str]:
    """The ``demonstrations`` check: a planner that does not declare demonstrations plans the
    same with and without them; one that declares them refuses to plan without them."""
    planner = make()
    if planner.wants_demonstrations():
        bare = planner.plan(keypoints, limits, rng=_rng())
        if bare.status is not Status.INVALID_INPUT:
            return [f"declares demonstrations but planned without them: {bare.status.value}"]
        return []
    offered = planner.plan(keypoints, limits, rng=_rng(3), demonstrations=_demonstrations())
    bare = make().plan(keypoints, limits, rng=_rng(3))
    if offered.status != bare.status:
        return [f"demonstrations it does not declare changed its status: {bare.status.value} "
                f"without, {offered.status.value} with"]  # fmt: skip
    a, b = offered.trajectory, bare.trajectory
    if a is not None and b is not None and not np.array_equal(a.q, b.q):
        again = make().plan(keypoints, limits, rng=_rng(3)).trajectory
        if again is None or not np.array_equal(again.q, b.q):
            return []  # not deterministic: the ``deterministic`` check says so
        return ["demonstrations it does not declare changed its plan"]
    return []


@dataclass(frozen=True)
class ContractCheck:
    """One check of the planner contract.

    Attributes:
        name: short id (``plans``, ``deterministic``, ...).
        doc: one line saying what it demands.
        run: ``run(make, keypoints, limits) -> problems`` ([] when the planner passes).
    """

    name: str
    doc: str
    run: Callable[[PlannerFactory, Keypoints, Limits], list[str]]


CONTRACT_CHECKS: tuple[ContractCheck, ...] = (
    ContractCheck("plans", "reasonable keypoints: ok, its dt, finite, duration, keypoints within "
                  "tolerance, its limits, a plan time", check_plans),
    ContractCheck("deterministic", "the same seed gives the same trajectory", check_deterministic),
    ContractCheck("hopeless-limits", "limits 1000x too tight give a status, not an exception",
                  check_hopeless_limits),
    ContractCheck("too-few-keypoints", "two keypoints: ok, or invalid_input naming "
                  "min_keypoints", check_too_few_keypoints),
    ContractCheck("demonstrations", "sees the trial's recordings only if it declares them "
                  "(planned_from)", check_demonstrations),
)  # fmt: skip
"""Every check of the planner contract, in the order they run."""


@dataclass(frozen=True)
class CheckResult:
    """The outcome of one contract check.

    Attributes:
        name: the check's name.
        problems: what is wrong ([] when it passed).
    """

    name: str
    problems: tuple[str, ...]

    @property
    def passed(self) -> bool:
        """True when the check found nothing wrong."""
        return not self.problems


def run_check(
    check: ContractCheck,
    make: PlannerFactory,
    keypoints: Keypoints | None = None,
    limits: Limits | None = None,
) -> CheckResult:
    """Run one check; an exception the planner raises is a failure of the check, not a crash.

    Args:
        check: the check.
        make: builds a fresh planner.
        keypoints: the keypoints (default: :func:`drinking_like_keypoints`).
        limits: the limits (default: the default robot profile's).
    """
    from trajbench.robot import load_profile

    keypoints = drinking_like_keypoints() if keypoints is None else keypoints
    limits = load_profile().limits if limits is None else limits
    try:
        problems = check.run(make, keypoints, limits)
    except Exception as exc:  # a planner bug the base class did not catch (constructor, Settings)
        problems = [f"raised {type(exc).__name__}: {exc}"]
    return CheckResult(check.name, tuple(problems))


def planner_factory(planner_id: str, **settings: Any) -> PlannerFactory:
    """A factory of the registered planner ``planner_id`` with ``settings`` (checked now).

    Raises:
        UnknownPlannerError: no such planner.
        InputError: a bad setting.
        MissingDependencyError: its optional dependencies are not installed.
    """
    from trajbench import planner_options, registry

    spec = registry.spec(planner_id)
    resolved = planner_options.resolve(spec, overrides=settings)
    planner_class = spec.load()
    return lambda: planner_class(resolved)


def check_planner(
    planner: str | PlannerFactory, settings: Mapping[str, Any] | None = None
) -> list[CheckResult]:
    """Run every contract check on one planner.

    Args:
        planner: a registered id (``NAME-vN`` or ``NAME``), or a factory of planners.
        settings: settings of a registered planner (e.g. ``{"n_generations": 10}``).

    Returns:
        One result a check, in the order of :data:`CONTRACT_CHECKS`.
    """
    make = planner_factory(planner, **dict(settings or {})) if isinstance(planner, str) else planner
    return [run_check(check, make) for check in CONTRACT_CHECKS]


def assert_planner_contract(
    planner: str | PlannerFactory, settings: Mapping[str, Any] | None = None
) -> None:
    """Raise ``AssertionError`` listing every failed check (for a plug-in's own pytest).

    Args:
        planner: a registered id, or a factory of planners.
        settings: settings of a registered planner.
    """
    failed = [r for r in check_planner(planner, settings) if not r.passed]
    if failed:
        broken = "; ".join(f"{r.name}: {', '.join(r.problems)}" for r in failed)
        raise AssertionError(f"planner contract broken: {broken}")


def shadowed_install(site_packages: str | Path | None = None) -> str | None:
    """Why the trajbench imported is not the one this environment installed, or None.

    An editable install puts an import hook in site-packages (``__editable___trajbench_*_finder``,
    named after the version only). When another environment's site-packages comes earlier on
    ``sys.path`` (``PYTHONPATH``, a ``.pth`` line that reuses its packages), its hook module
    shadows this environment's, and ``import trajbench`` silently loads the other checkout:
    a plug-in would then be checked against code it will not run with.

    Args:
        site_packages: this environment's site-packages (default: the interpreter's purelib).

    Returns:
        A one-line warning naming both locations, or None when the imported package is the
        installed one (or this environment has no trajbench installed of its own).
    """
    import json
    import sysconfig
    from importlib import metadata

    import trajbench

    folder = Path(site_packages or sysconfig.get_path("purelib"))
    dists = [d for d in metadata.distributions(path=[str(folder)])
             if (d.metadata["Name"] or "").lower() == "trajbench"]  # fmt: skip
    if not dists:
        return None
    imported = Path(trajbench.__file__).resolve().parent
    direct = json.loads(dists[0].read_text("direct_url.json") or "{}")
    if direct.get("dir_info", {}).get("editable"):
        source = Path(str(direct.get("url", "")).removeprefix("file://"))
        expected, how = source / "trajbench", f"in editable mode from {source}"
    else:
        expected, how = folder / "trajbench", f"in {folder}"
    if imported == expected.resolve():
        return None
    return (f"trajbench is imported from {imported}, but this environment installed it {how}: "
            "another environment's site-packages comes first on sys.path (PYTHONPATH?) and its "
            "editable-install import hook shadows this one; take it off the path, or install "
            "with `pip install -e . --config-settings editable_mode=strict`")  # fmt: skip
