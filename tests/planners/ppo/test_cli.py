"""The PPO commands: train-ppo saves reloadable policies; run --ablation runs Table 4's rows."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from tests.helpers import REPO
from trajbench import registry
from trajbench.cli import main
from trajbench.errors import InputError
from trajbench.experiment import with_ablation
from trajbench.store import ResultsStore

ONE_TRIAL = REPO / "data" / "demo" / "DEMO01DR1angles.csv"


def test_train_ppo_saves_a_policy_that_reloads(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    from trajbench.planners.ppo import load

    result = CliRunner().invoke(main, ["train-ppo", "--dataset", str(ONE_TRIAL), "--out",
                                       str(tmp_path), "--no-progress"])  # fmt: skip
    assert result.exit_code == 0, result.output
    folder = tmp_path / "DEMO01_DR1"
    assert {"trained.json", "seed_0.zip", "curve.csv"} <= {p.name for p in folder.iterdir()}
    curve = np.loadtxt(folder / "curve.csv", delimiter=",", skiprows=1)
    assert curve.shape[0] > 10 and np.isfinite(curve).all()
    a = load(folder).trajectory(0.01)
    b = load(folder).trajectory(0.01)
    assert np.array_equal(a.q, b.q) and a.n_samples > 500


def test_run_with_ablation_stores_each_reward_row(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    args = ["run", "--planners", "quintic,ppo", "--ablation", "--dataset", str(ONE_TRIAL),
            "--out", str(tmp_path), "--no-progress", "--no-report"]  # fmt: skip
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    with ResultsStore(tmp_path / "results.sqlite") as store:
        runs = store.runs(store.latest_experiment())
    assert set(runs.planner) == {"quintic", *registry.PPO_ABLATIONS}
    ablations = {r.planner: r.params_json for r in runs.itertuples()}
    assert '"ablation": "tracking"' in ablations["ppo-ablation-tracking"]


def test_ablation_needs_ppo() -> None:
    with pytest.raises(InputError, match="needs ppo"):
        with_ablation(["quintic"])
    assert with_ablation(["ppo"]) == tuple(registry.PPO_ABLATIONS)
    assert "ppo-ablation-full" not in {s.name for s in registry.specs()}, "not part of 'all'"


def test_reward_overrides_reach_the_config() -> None:
    pytest.importorskip("stable_baselines3")
    planner = registry.make("ppo", variant="reconstructed", reward={"w_jerk": 2.5})
    assert planner.config.reward.w_jerk == 2.5
    assert registry.make("ppo", paper_reward={"lam": 0.2}).config.paper_reward.lam == 0.2
    with pytest.raises(InputError, match="variant 'paper' does not use") as info:
        registry.make("ppo", reward={"w_jerk": 2.5})
    assert info.value.field == "ppo.reward.w_jerk"
    with pytest.raises(InputError, match="variant 'reconstructed' does not use"):
        registry.make("ppo", variant="reconstructed", paper_reward={"lam": 0.2})
    with pytest.raises(InputError, match=r"ppo\.reward\.w_bogus: is not a setting"):
        registry.make("ppo", variant="reconstructed", reward={"w_bogus": 1.0})


def _run_with(tmp_path: Path, *options: str) -> tuple[object, Path]:
    out = tmp_path / "out"
    args = ["run", "--planners", "ppo", "--dataset", str(ONE_TRIAL), "--out", str(out),
            "--no-progress", "--no-report"]  # fmt: skip
    for option in options:
        args += ["--planner-opt", option]
    return CliRunner().invoke(main, args), out


@pytest.mark.parametrize(
    ("option", "field"),
    [("ppo.reward.w_jerk=2", "ppo.reward.w_jerk"), ("ppo.variant=printed", "ppo.variant")],
)
def test_run_refuses_reward_settings_the_variant_ignores(
    tmp_path: Path, option: str, field: str
) -> None:
    """A reward setting the chosen variant would ignore, or an unknown variant, is exit 2 with
    the field named and nothing written."""
    result, out = _run_with(tmp_path, option)
    assert result.exit_code == 2, result.output
    assert f"field {field}" in result.output
    assert not out.exists(), "nothing written"


def test_run_takes_the_reconstructed_rewards_weight_under_its_variant(tmp_path: Path) -> None:
    result, out = _run_with(tmp_path, "ppo.variant=reconstructed", "ppo.reward.w_jerk=2")
    assert result.exit_code == 0, result.output
    with ResultsStore(out / "results.sqlite") as store:
        runs = store.runs(store.latest_experiment())
    assert '"variant": "reconstructed"' in runs.params_json.iloc[0]
    assert '"w_jerk": 2' in runs.params_json.iloc[0]
