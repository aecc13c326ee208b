"""Sweeps: grid and seeded random points, validation of the file, runs stored per point."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.helpers import REPO
from trajbench.errors import InputError
from trajbench.store import ResultsStore
from trajbench.sweep import best, load_sweep, nested, points, run_sweep

QUINTIC_SWEEP = REPO / "examples" / "sweeps" / "quintic_rules.toml"


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(text)
    return path


def test_grid_is_the_cartesian_product() -> None:
    config = load_sweep(QUINTIC_SWEEP)
    pts = points(config)
    assert len(pts) == 4
    assert pts[0] == {"velocity_rule": "heuristic", "acceleration_rule": "difference"}


def test_random_points_are_seeded(tmp_path: Path) -> None:
    text = """name = "r"\nplanner = "ppo"\nsearch = "random"\nsamples = 6\nseed = {seed}
[space]\n"paper_reward.lam" = {{ low = 0.1, high = 10.0, log = true }}
"paper_reward.w_velocity" = [1, 2]\n"""
    a = points(load_sweep(_write(tmp_path, text.format(seed=3))))
    b = points(load_sweep(_write(tmp_path, text.format(seed=3))))
    c = points(load_sweep(_write(tmp_path, text.format(seed=4))))
    assert a == b and a != c and len(a) == 6
    assert all(0.1 <= p["paper_reward.lam"] <= 10.0 and p["paper_reward.w_velocity"] in (1, 2)
               for p in a)  # fmt: skip


def test_dotted_names_nest() -> None:
    assert nested({"reward.w_jerk": 1, "reward.w_vel": 2, "profile": "quick"}) == {
        "reward": {"w_jerk": 1, "w_vel": 2},
        "profile": "quick",
    }


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ('planner = "quintic"\n[space]\nx = [1]\n', "name"),
        ('name = "a"\nplanner = "quintic"\nsearch = "grid"\n[space]\nx = 3\n', "space.x"),
        ('name = "a"\nplanner = "quintic"\nsearch = "bogus"\n[space]\nx = [1]\n', "search"),
        ('name = "a"\nplanner = "q"\nsearch = "random"\n[space]\nx = {low = 2, high = 1}\n',
         "space.x"),
        ('name = "a"\nplanner = "quintic"\ncolour = "red"\n[space]\nx = [1]\n', "unknown key"),
    ],
)  # fmt: skip
def test_bad_sweep_files_name_the_field(tmp_path: Path, text: str, field: str) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(InputError, match=field) as info:
        load_sweep(path)
    assert str(path) in str(info.value)


def test_sweep_runs_each_point_and_resume_reuses_them(tmp_path: Path) -> None:
    config = load_sweep(QUINTIC_SWEEP)
    results = run_sweep(config, tmp_path, progress=False)
    assert [r.n for r in results] == [5, 5, 5, 5]
    top = best(config, results)
    assert top is not None and top.mean == min(r.mean for r in results)
    with ResultsStore(tmp_path / "results.sqlite") as store:
        assert len(store.experiments()) == 4
        assert all(n.startswith("sweep:quintic-rules:") for n in store.experiments().name)
    again = run_sweep(config, tmp_path, progress=False, resume=True)
    assert [r.experiment_id for r in again] == [r.experiment_id for r in results]
    assert [r.mean for r in again] == [r.mean for r in results]
    with ResultsStore(tmp_path / "results.sqlite") as store:
        assert len(store.experiments()) == 4, "resume reuses complete points"
