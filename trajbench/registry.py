"""The planner registry: versioned ids mapped to lazily imported entry points.

Modelled on Gymnasium's ``envs/registration.py``::

    register("quintic-v1", entry_point="trajbench.planners.quintic:QuinticPlanner")
    planner = make("quintic", dt=0.01)      # the newest version of "quintic"

An id is ``NAME-vN`` (:data:`ID_RULE`); a bare ``NAME`` means its newest version. Third-party
packages register planners through the ``trajbench.planners`` entry-point group
(``NAME-vN = "pkg.mod:Class"``); an entry point whose name breaks the rule, or takes an id that is
already registered, is refused with an error that names its distribution.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import metadata
from typing import TYPE_CHECKING, Any

from trajbench.entry_points import load_entry_point
from trajbench.errors import InputError, UnknownPlannerError

if TYPE_CHECKING:
    from trajbench.planners.base import Planner, PlannerSettings

_ID_RE = re.compile(r"^(?P<name>[a-z0-9][a-z0-9_-]*?)-v(?P<version>\d+)$")
ENTRY_POINT_GROUP = "trajbench.planners"

ID_RULE = (
    "a planner id is NAME-vN: NAME of lower-case letters, digits, '-' and '_' (starting with a "
    "letter or digit), then '-v' and a version number, e.g. 'my-planner-v1'"
)
"""The planner id rule, as the error messages state it."""


@dataclass(frozen=True)
class PlannerSpec:
    """A registered planner.

    Attributes:
        id: ``NAME-vN``.
        entry_point: ``"package.module:Class"``, imported on first use.
        kwargs: default constructor arguments.
        extra: the ``pip install trajbench[EXTRA]`` that provides its optional dependencies.
        description: one line for ``trajbench list planners``.
        in_all: part of ``--planners all`` (variants such as the PPO ablations are not).
        settings: ``"package.module:Class"`` of the planner's settings when they can be imported
            without the planner's own dependencies; None: the planner class's ``Settings``.
        distribution: ``"NAME VERSION"`` of the package whose entry point registered it (None:
            registered in code, e.g. built in).
    """

    id: str
    entry_point: str
    kwargs: Mapping[str, Any] = field(default_factory=dict)
    extra: str | None = None
    description: str = ""
    in_all: bool = True
    settings: str | None = None
    distribution: str | None = None

    @property
    def name(self) -> str:
        """The id without its version."""
        return split_id(self.id)[0]

    @property
    def version(self) -> int:
        """The id's version number."""
        return split_id(self.id)[1]

    def load(self) -> type[Planner]:
        """Import and return the planner class.

        Raises:
            MissingDependencyError: an optional dependency is missing (names the extra).
        """
        planner_class: type[Planner] = load_entry_point(
            self.entry_point, what=f"planner {self.id!r}", extra=self.extra
        )
        return planner_class

    def summary(self) -> str:
        """The one line ``trajbench list planners`` shows: :attr:`description`, else the
        planner class's ``description`` (or its docstring's first line), imported now."""
        if self.description:
            return self.description
        try:
            planner_class = self.load()
        except (InputError, ImportError) as exc:
            return f"(cannot be imported: {exc})"
        doc = (planner_class.__doc__ or "").strip().splitlines()
        return planner_class.description or (doc[0] if doc else "")

    def settings_type(self) -> type[PlannerSettings]:
        """The planner's settings class (:attr:`settings`, else the class's ``Settings``).

        Raises:
            MissingDependencyError: the planner (whose class holds them) cannot be imported.
        """
        if self.settings is None:
            return self.load().Settings
        kind: type[PlannerSettings] = load_entry_point(
            self.settings, what=f"the settings of planner {self.id!r}", extra=self.extra
        )
        return kind

    def make(self, **kwargs: Any) -> Planner:
        """Construct the planner; ``kwargs`` override the spec's defaults."""
        return self.load()(**{**self.kwargs, **kwargs})


_REGISTRY: dict[str, PlannerSpec] = {}
_ENTRY_POINTS_LOADED = False


def split_id(planner_id: str) -> tuple[str, int]:
    """Split ``NAME-vN`` into ``(NAME, N)``.

    Raises:
        InputError: when the id breaks :data:`ID_RULE`.
    """
    match = _ID_RE.match(planner_id)
    if not match:
        raise InputError(f"planner id {planner_id!r} is not valid: {ID_RULE}", field="id",
                         value=planner_id)  # fmt: skip
    return match["name"], int(match["version"])


def register(
    id: str,
    entry_point: str,
    *,
    kwargs: Mapping[str, Any] | None = None,
    extra: str | None = None,
    description: str = "",
    in_all: bool = True,
    settings: str | None = None,
    distribution: str | None = None,
) -> PlannerSpec:
    """Register a planner under a versioned id; re-registering an id replaces it.

    Args:
        id: ``NAME-vN``.
        entry_point: ``"package.module:Class"`` of the planner.
        kwargs: settings the id fixes (Table 4's ablation planners fix ``ablation``).
        extra: the ``trajbench[EXTRA]`` that installs its optional dependencies.
        description: one line for ``trajbench list planners``.
        in_all: part of ``--planners all``.
        settings: ``"package.module:Class"`` of its settings, when importable on its own.
        distribution: the package that registered it through an entry point.
    """
    split_id(id)
    if ":" not in entry_point:
        raise InputError(
            f"entry point {entry_point!r} must be 'module:Class'", field="entry_point", value=id
        )
    spec = PlannerSpec(id, entry_point, dict(kwargs or {}), extra, description, in_all, settings,
                       distribution)  # fmt: skip
    _REGISTRY[id] = spec
    return spec


def _distribution(ep: metadata.EntryPoint) -> str:
    """``"NAME VERSION"`` of the distribution that declares an entry point."""
    dist = ep.dist
    if dist is None:
        return "an unknown distribution"
    return f"{dist.metadata['Name'] or dist.name} {dist.version}"


def _load_entry_points() -> None:
    """Register the planners of the ``trajbench.planners`` entry-point group, once.

    Raises:
        InputError: an entry point whose name breaks :data:`ID_RULE`, whose value is not
            ``module:Class``, or whose id is already registered (names the distribution).
    """
    global _ENTRY_POINTS_LOADED
    if _ENTRY_POINTS_LOADED:
        return
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        where = (f"the {ENTRY_POINT_GROUP!r} entry point {ep.name} = {ep.value!r} of "
                 f"{_distribution(ep)}")  # fmt: skip
        if not _ID_RE.match(ep.name):
            raise InputError(f"{where}: {ep.name!r} is not a valid id: {ID_RULE}",
                             field="entry_point", value=ep.name)  # fmt: skip
        if ep.name in _REGISTRY:
            taken = _REGISTRY[ep.name].distribution or "trajbench itself"
            raise InputError(f"{where}: id {ep.name!r} is already registered by {taken}; "
                             "give the plug-in another name or version",
                             field="entry_point", value=ep.name)  # fmt: skip
        if ":" not in ep.value:
            raise InputError(f"{where}: the value must be 'package.module:Class'",
                             field="entry_point", value=ep.value)  # fmt: skip
        register(ep.name, ep.value, distribution=_distribution(ep))
    _ENTRY_POINTS_LOADED = True


def specs(*, everything: bool = False) -> list[PlannerSpec]:
    """The newest version of every registered planner, in registration order.

    Args:
        everything: include the planners that are not part of ``all`` (``in_all=False``).
    """
    _load_entry_points()
    newest: dict[str, PlannerSpec] = {}
    for spec in _REGISTRY.values():
        if spec.name not in newest or spec.version > newest[spec.name].version:
            newest[spec.name] = spec
    return [s for s in newest.values() if everything or s.in_all]


def spec(planner_id: str) -> PlannerSpec:
    """The spec of ``NAME-vN``, or of the newest version of ``NAME``.

    Raises:
        UnknownPlannerError: no such planner; the message suggests the nearest ids.
    """
    _load_entry_points()
    if planner_id in _REGISTRY:
        return _REGISTRY[planner_id]
    versions = [s for s in _REGISTRY.values() if s.name == planner_id]
    if versions:
        return max(versions, key=lambda s: s.version)
    known = sorted({s.name for s in _REGISTRY.values()} | set(_REGISTRY))
    close = difflib.get_close_matches(planner_id, known, n=3, cutoff=0.5)
    hint = f" Did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
    raise UnknownPlannerError(
        f"unknown planner {planner_id!r}.{hint} "
        f"Known planners: {', '.join(s.name for s in specs(everything=True))}",
        field="planners",
        value=planner_id,
    )


def make(planner_id: str, **kwargs: Any) -> Planner:
    """Construct a registered planner; ``kwargs`` override the spec's defaults."""
    return spec(planner_id).make(**kwargs)


def resolve(selection: str | list[str]) -> list[PlannerSpec]:
    """Planner specs for ``"all"``, a comma-separated string, or a list of ids.

    Raises:
        UnknownPlannerError: for the first unknown id.
        InputError: for an empty selection, an empty item, or a planner selected twice.
    """
    if isinstance(selection, str):
        selection = [s.strip() for s in selection.split(",")]
    if any(not s for s in selection) and any(selection):
        raise InputError(
            f"empty planner id in {','.join(selection)!r}", field="planners", value=selection
        )
    if "all" in selection:
        if len(selection) > 1:
            raise InputError(
                f"'all' cannot be combined with other planners: {selection}", field="planners"
            )
        return specs()
    if not any(selection):
        raise InputError("no planners selected; give ids or 'all'", field="planners")
    found = [spec(s) for s in selection]
    seen: dict[str, str] = {}
    for asked, got in zip(selection, found, strict=True):
        if got.id in seen:
            raise InputError(
                f"planner {got.id!r} selected twice (as {seen[got.id]!r} and {asked!r})",
                field="planners",
                value=asked,
            )
        seen[got.id] = asked
    return found


def _register_builtins() -> None:
    builtins = [
        ("quintic-v1", "trajbench.planners.quintic:QuinticPlanner", None,
         "fifth-order polynomial through the keypoints (the paper's baseline)"),
        ("quintic-rest-v1", "trajbench.planners.quintic:RestToRestQuinticPlanner", None,
         "fifth-order polynomial, at rest at every keypoint"),
        ("quintic-c4-v1", "trajbench.planners.quintic:GlobalQuinticPlanner", None,
         "C4 quintic spline through the keypoints (their minimum-jerk interpolant)"),
        ("spline-v1", "trajbench.planners.spline:SplinePlanner", None,
         "clamped cubic spline through the keypoints (the paper's reference Q_ref)"),
        ("ppo-v1", "trajbench.planners.ppo:PPOPlanner", "rl",
         "PPO corrections of the spline reference, multi-objective reward (the paper's method)"),
        ("casadi-minjerk-v1", "trajbench.planners.casadi_minjerk:CasadiMinJerkPlanner", None,
         "minimum-jerk optimal control (CasADi + IPOPT), keypoints within 0.01 rad, all limits"),
        ("ruckig-v1", "trajbench.planners.ruckig_timing:RuckigPlanner", None,
         "jerk-limited Ruckig segments between the keypoints, at the human's timing if possible"),
        ("toppra-v1", "trajbench.planners.toppra_timing:ToppraPlanner", None,
         "time-optimal TOPP-RA retiming of the spline path (hold_duration=True: human's duration)"),
        ("bspline-pso-v1", "trajbench.planners.bspline_pso:BSplinePSOPlanner", None,
         "quintic B-spline through the keypoints, segment times by PSO for least jerk (ref. [11])"),
        ("promp-v1", "trajbench.planners.lfd.promp:ProMPPlanner", "lfd",
         "ProMP learned from the other trials of the subject, task and arm, through the keypoints"),
        ("dmp-v1", "trajbench.planners.lfd.dmp:DMPPlanner", "lfd",
         "DMP imitating the trial's own recording, first to last keypoint (misses the others)"),
    ]  # fmt: skip
    for planner_id, entry_point, extra, description in builtins:
        settings = PPO_SETTINGS if entry_point.endswith(":PPOPlanner") else None
        register(planner_id, entry_point, extra=extra, description=description, settings=settings)
    # Table 4's reward ablation: `trajbench run --planners ppo --ablation` runs these in place of
    # `ppo`; they are not part of "all" (each trains a policy per trial).
    for name, ablation in PPO_ABLATIONS.items():
        register(f"{name}-v1", "trajbench.planners.ppo:PPOPlanner", kwargs={"ablation": ablation},
                 extra="rl", description=f"ppo with the reward of Table 4 row '{ablation}'",
                 in_all=False, settings=PPO_SETTINGS)  # fmt: skip


PPO_SETTINGS = "trajbench.planners.ppo.settings:PPOSettings"
"""The ppo planners' settings, importable without torch."""

PPO_ABLATIONS = {
    "ppo-ablation-tracking": "tracking",
    "ppo-ablation-smooth": "tracking+smooth+jerk",
    "ppo-ablation-velocity": "tracking+smooth+jerk+velocity",
    "ppo-ablation-full": "full",
}
"""Planner names of Table 4's rows -> the ``ablation`` argument of the ppo planner."""


_register_builtins()
