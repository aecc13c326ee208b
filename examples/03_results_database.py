"""03: run a small experiment and read its results database with pandas.

python examples/03_results_database.py [OUT_DIR]
"""

from __future__ import annotations

import sys
import tempfile

from trajbench.experiment import ExperimentConfig
from trajbench.runner import run_experiment
from trajbench.store import ResultsStore


def main() -> None:
    """Run quintic and spline on one demo subject and print the jerk SD per planner and joint."""
    out = sys.argv[1] if len(sys.argv) > 1 else tempfile.mkdtemp(prefix="trajbench-example-")
    config = ExperimentConfig(planners=("quintic", "spline"), subjects=("DEMO01",))
    outcome = run_experiment(config, out, progress=False)
    with ResultsStore(outcome.db_path) as store:
        df = store.metrics(outcome.experiment_id)
    jerk = df[(df.metric == "std_jerk") & (df.joint != "all")]
    table = jerk.pivot_table(index="planner", columns="joint", values="value", aggfunc="mean")
    print(f"results in {outcome.db_path}\njerk SD [rad/s^3], mean over trials:\n{table.round(2)}")


if __name__ == "__main__":
    main()
