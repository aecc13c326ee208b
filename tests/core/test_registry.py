"""The planner registry: versioned ids, lazy loading, helpful errors."""

from __future__ import annotations

import pytest

from trajbench import registry
from trajbench.errors import InputError, MissingDependencyError, UnknownPlannerError
from trajbench.planners.quintic import QuinticPlanner


def test_bare_name_resolves_to_newest_version() -> None:
    registry.register("quintic-v9", "trajbench.planners.quintic:QuinticPlanner")
    try:
        assert registry.spec("quintic").id == "quintic-v9"
        assert registry.spec("quintic-v1").id == "quintic-v1"
    finally:
        registry._REGISTRY.pop("quintic-v9")
    assert registry.spec("quintic").id == "quintic-v1"


def test_make_builds_the_planner_with_kwargs() -> None:
    planner = registry.make("quintic", dt=0.02, velocity_rule="zero")
    assert isinstance(planner, QuinticPlanner)
    assert planner.dt == 0.02 and planner.velocity_rule == "zero"


def test_unknown_id_suggests_the_nearest() -> None:
    with pytest.raises(UnknownPlannerError, match="Did you mean 'quintic'"):
        registry.spec("quintik")


def test_resolve_all_and_lists() -> None:
    names = [s.name for s in registry.resolve("all")]
    assert {"quintic", "spline"} <= set(names)
    assert [s.name for s in registry.resolve("spline, quintic")] == ["spline", "quintic"]
    assert registry.resolve(["all"]) == registry.resolve("all")
    with pytest.raises(InputError, match="cannot be combined"):
        registry.resolve("all,quintic")
    with pytest.raises(InputError, match="no planners selected"):
        registry.resolve(" , ")


def test_id_without_version_is_rejected() -> None:
    with pytest.raises(InputError, match="NAME-vN"):
        registry.register("noversion", "x:Y")


def test_missing_optional_dependency_names_the_extra() -> None:
    registry.register("ghost-v1", "nonexistent_pkg_xyz.mod:Ghost", extra="rl")
    try:
        with pytest.raises(MissingDependencyError, match=r"trajbench\[rl\]"):
            registry.make("ghost")
    finally:
        registry._REGISTRY.pop("ghost-v1")
