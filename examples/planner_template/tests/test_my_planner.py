"""The plug-in's own tests: trajbench's planner contract, run on the installed planner."""

from trajbench.testing import CONTRACT_CHECKS, assert_planner_contract, planner_factory, run_check


def test_my_planner_meets_the_contract() -> None:
    assert_planner_contract("my-planner")


def test_each_check_with_a_setting() -> None:
    make = planner_factory("my-planner", hold_s=0.1)
    for check in CONTRACT_CHECKS:
        result = run_check(check, make)
        assert result.passed, (check.name, result.problems)
