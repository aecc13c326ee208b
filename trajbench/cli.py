"""The ``trajbench`` command and its sub-commands (error handling, exit codes and the shared
options are in ``trajbench.cli_support``).

Exit codes: 0 success, 1 a regression or failed check, 2 bad input (one line on stderr naming the
file, field and value; nothing written), 130 interrupted.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from trajbench import __version__
from trajbench.cli_support import (
    dataset_options,
    echo_warnings,
    execution_options,
    executor_options,
    exit_if_failed,
    experiment_option,
    handle_errors,
    planner_opt_option,
    plants_option,
    profile_option,
    progress_option,
    split_list,
    units_option,
    write_output,
)
from trajbench.data.feasibility_cli import feasibility as feasibility_command
from trajbench.data.markers.cli import data as data_command
from trajbench.errors import InputError
from trajbench.report.cli import check_command, formats_option, report_command
from trajbench.report.explorer_cli import explore_command
from trajbench.ros.cli import COMMANDS as ros_commands
from trajbench.testing_cli import check_planner_command
from trajbench.validate.link.cli import robot as robot_command

if TYPE_CHECKING:
    from trajbench.validate.drive import DriveSettings


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="trajbench")
def main() -> None:
    """Plan, score, replay and compare rehabilitation-robot trajectories."""
    echo_warnings()


@main.command()
@click.option(
    "--planners",
    default="all",
    show_default=True,
    help="'all' or a comma-separated list of planner ids (see `trajbench list planners`).",
)
@dataset_options
@click.option(
    "--seeds", type=int, default=1, show_default=True, help="Seeds per stochastic planner (0..N-1)."
)
@click.option("--dt", type=float, default=0.01, show_default=True, help="Sample period [s].")
@click.option(
    "--fit",
    type=click.Choice(["reject", "clamp", "record"]),
    default="reject",
    show_default=True,
    help="Angles outside the range of motion: reject the dataset, clamp them (recorded), or "
    "record the trial as an outcome (every run of it infeasible, with the reason).",
)
@click.option(
    "--robot", default="rehab4dof", show_default=True, help="Robot profile name or TOML path."
)
@click.option(
    "--patient",
    type=click.Path(dir_okay=False),
    default=None,
    help="Patient profile TOML (the affected limb's range of motion, speed scale).",
)
@profile_option(
    "Training budget of learning planners (ppo); the same setting as "
    "--planner-opt ppo.profile=..., so give one of them"
)
@click.option(
    "--ablation",
    is_flag=True,
    default=False,
    help="Run ppo as Table 4's reward ablation (tracking; +smooth+jerk; +velocity; full).",
)
@executor_options
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False),
    default="reports/latest",
    show_default=True,
    help="Results folder (results.sqlite, summary.md).",
)
@click.option(
    "--validate",
    "validate_with",
    type=click.Choice(["none", "mujoco", "link", "myoarm"]),
    default="none",
    show_default=True,
    help="Execute every plan on the MuJoCo model or over the robot link (--link), or replay it"
    " on the musculoskeletal myoArm (muscle stretch, joint torques; trajbench[myo]).",
)
@execution_options
@progress_option
@click.option(
    "--report/--no-report",
    default=True,
    show_default=True,
    help="Write report.html and report.md into the results folder when the run ends"
    " (--no-report: the fast loop for iterating on a planner; `trajbench report` later).",
)
@formats_option
@units_option
@planner_opt_option("A planner's setting (repeatable), e.g. toppra.hold_duration=true.")
@handle_errors
def run(planners: str, dataset: str, subjects: str | None, side: str | None, n_keypoints: int,
        seeds: int, dt: float, fit: str, robot: str, patient: str | None, profile: str | None,
        ablation: bool, executor: str, workers: int, ray_address: str | None, resume: bool,
        out_dir: str, validate_with: str, mode: str, link: str | None, key_file: str | None,
        drive_opts: tuple[str, ...], plants: int, progress: bool, report: bool, formats: str,
        units: str, planner_opts: tuple[str, ...]) -> None:  # fmt: skip
    """Plan every trial with every planner, score the plans and store the results."""
    from trajbench import registry
    from trajbench.executors import make_executor
    from trajbench.experiment import ExperimentConfig, with_ablation
    from trajbench.metrics.catalogue import check_units
    from trajbench.planner_options import parse_planner_options
    from trajbench.registry import PPO_ABLATIONS
    from trajbench.report.formats import parse_formats
    from trajbench.runner import run_experiment
    from trajbench.summary import markdown_summary, summarize, text_table

    check_units(units)
    if validate_with == "link" and not link:  # refused before anything is planned or written
        raise InputError("--validate link needs --link udp://HOST:PORT", field="link")
    figure_formats = parse_formats(formats)
    drive = _drive_settings(drive_opts, validate_with, mode)
    if plants and validate_with != "mujoco":
        raise InputError("--plants replays on MuJoCo: add --validate mujoco", field="plants")
    _require_replay(validate_with)
    selected = tuple(p.strip() for p in planners.split(","))
    registry.resolve(list(selected))  # an empty or repeated id is refused before anything runs
    kwargs = parse_planner_options(planner_opts, selected)
    if ablation and "ppo" in kwargs:  # the ablation variants are ppo with another reward
        kwargs.update({name: dict(kwargs["ppo"]) for name in PPO_ABLATIONS})
    config = ExperimentConfig(
        planner_kwargs=kwargs,
        planners=with_ablation(selected) if ablation else selected,
        dataset=dataset,
        subjects=split_list(subjects),
        side=side,
        keypoints=n_keypoints,
        seeds=seeds,
        dt=dt,
        fit=fit,
        robot=robot,
        patient=patient,
        profile=profile,
    )
    outcome = run_experiment(
        config,
        out_dir,
        executor=make_executor(executor, workers=workers, address=ray_address),
        progress=progress,
        resume=resume,
    )
    unvalidated = None
    if validate_with != "none":
        from trajbench.validate.results import describe, validate_results

        summary = validate_results(
            outcome.db_path,
            source=validate_with,
            experiment_id=outcome.experiment_id,
            mode=mode,
            link=link,
            key_file=key_file,
            progress=progress,
            drive=drive,
            plants=plants,
        )
        click.echo(describe(summary), err=True)
        unvalidated = summary
    for notice in outcome.notices:
        click.echo(f"warning: {notice}", err=True)
    result = summarize(outcome.db_path, outcome.experiment_id, units)
    click.echo(text_table(result))
    md = markdown_summary(result, outcome.db_path)
    (Path(out_dir) / "summary.md").write_text(md, encoding="utf-8")
    click.echo(f"\nresults: {outcome.db_path} (experiment {outcome.experiment_id})")
    click.echo(f"summary: {Path(out_dir) / 'summary.md'}")
    if report:
        from trajbench.report import write_report

        path = write_report(outcome.db_path, out_dir, outcome.experiment_id, units=units,
                            formats=figure_formats)  # fmt: skip
        click.echo(f"report: {path}")
    if unvalidated is not None:  # the results are stored; the exit code says what is missing
        exit_if_failed(len(unvalidated.failed), unvalidated.attempted,
                       f"runs could not be validated on {unvalidated.source}")  # fmt: skip


def _require_replay(source: str) -> None:
    """Refuse ``--validate myoarm`` without its package before anything is planned."""
    if source == "myoarm":
        from trajbench.validate.myoarm import require_myo_sim

        require_myo_sim()


def _drive_settings(options: tuple[str, ...], source: str, mode: str) -> DriveSettings | None:
    """``--drive`` options as settings, checked against where plans are executed (``mujoco``,
    ``link`` or ``none``) before anything is run or written; None without options.

    Raises:
        InputError: a bad option, or drive settings where no pneumatic replay runs.
    """
    if not options:
        return None
    from trajbench.validate.drive import parse_drive_options
    from trajbench.validate.results import check_drive_use

    drive = parse_drive_options(options)
    if source == "none":
        raise InputError(
            "--drive sets the MuJoCo replay's drives: add --validate mujoco",
            field="drive",
            value=options[0],
        )
    check_drive_use(drive, source=source, mode=mode)
    return drive


@main.command()
@click.argument("results", type=click.Path(dir_okay=True))
@click.option(
    "--format",
    "fmt",
    type=click.Choice(["csv", "json", "mot", "mcap"]),
    default="csv",
    show_default=True,
    help="Metrics: csv or json. With --trajectories: csv, json (ROS JointTrajectory) or mot. "
    "mcap: plans and executed motions as a ROS 2 bag (needs trajbench[ros]; docs/ros.md).",
)
@click.option(
    "--trajectories",
    is_flag=True,
    default=False,
    help="Write every stored plan (positions, velocities, accelerations, time from start), one "
    "file a run, into --out (default: RESULTS/trajectories).",
)
@experiment_option
@click.option(
    "--out",
    "out_file",
    type=click.Path(),
    default=None,
    help="Write here instead of standard output (with --trajectories: a folder; with mcap: "
    "the bag folder, new; default RESULTS/rosbag).",
)
@click.option(
    "--ros-release",
    type=click.Choice(["humble", "jazzy"]),
    default="jazzy",
    show_default=True,
    help="json and mcap: check every plan against this release's JointTrajectoryController.",
)
@click.option(
    "--ros-check",
    type=click.Choice(["warn", "refuse"]),
    default="warn",
    show_default=True,
    help="A plan the controller would refuse: name it on stderr, or write nothing (exit 1).",
)
@handle_errors
def export(results: str, fmt: str, trajectories: bool, experiment: int | None,
           out_file: str | None, ros_release: str, ros_check: str) -> None:  # fmt: skip
    """Export the long metric table, with --trajectories every plan, or with --format mcap
    every plan and executed motion as a ROS 2 bag.

    Metric columns: experiment, trial, planner, seed, status, joint, metric, value, unit (SI).
    """
    from trajbench.store import ResultsStore, export_rows, results_db

    if fmt == "mot" and not trajectories:
        raise InputError("--format mot writes trajectories: add --trajectories", field="format")
    db = results_db(results)
    if fmt == "mcap" or (trajectories and fmt == "json"):
        from trajbench.ros.cli import export_ros

        export_ros(db, fmt, experiment, out_file, ros_release, refuse=ros_check == "refuse")
        return
    if trajectories:
        from trajbench.export import export_trajectories

        folder = Path(out_file) if out_file else db.parent / "trajectories"
        with ResultsStore(db, readonly=True) as store:
            eid = store.complete_experiment(experiment)
            written = export_trajectories(store, eid, folder, fmt)
        click.echo(f"wrote {len(written) - 1} plans ({fmt}) and {written[-1]}")
        return
    with ResultsStore(db, readonly=True) as store:
        eid = store.complete_experiment(experiment)
        df = export_rows(store, eid)
    text = df.to_csv(index=False) if fmt == "csv" else df.to_json(orient="records", indent=1)
    if out_file:
        write_output(out_file, text)
    else:
        click.echo(text, nl=False)


@main.command()
@click.option(
    "--dataset-dir",
    default="../shared/data/ue_adl",
    show_default=True,
    type=click.Path(file_okay=False),
    help="The UE-ADL folder of subject folders.",
)
@click.option(
    "--tasks",
    default="all",
    show_default=True,
    help="'all' or a comma-separated list of task ids or names (see `trajbench list tasks`).",
)
@click.option(
    "--planners",
    default="all",
    show_default=True,
    help="'all' or a comma-separated list of planner ids.",
)
@click.option("--subjects", default=None, help="Only these subjects (comma-separated).")
@click.option("--side", type=click.Choice(["L", "R"]), default=None, help="Only this arm.")
@click.option("--seeds", type=int, default=1, show_default=True, help="Seeds a stochastic planner.")
@click.option(
    "--keypoints",
    "n_keypoints",
    type=int,
    default=None,
    help="Keypoints K of every task [default: each task's own, docs/tasks.md].",
)
@profile_option("Training budget of learning planners (ppo)")
@planner_opt_option("A planner's setting (repeatable), as for `trajbench run`.")
@click.option(
    "--validate",
    "validate_with",
    type=click.Choice(["none", "mujoco", "myoarm"]),
    default="none",
    show_default=True,
    help="Replay every plan on the MuJoCo model (the leaderboard's executed tracking error) or"
    " on myoArm (its muscle stretch velocity; trajbench[myo]).",
)
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False),
    default="reports/suite",
    show_default=True,
    help="Results folder (one experiment a task, leaderboard.md, leaderboard.csv).",
)
@plants_option
@executor_options
@progress_option
@handle_errors
def suite(dataset_dir: str, tasks: str, planners: str, subjects: str | None, side: str | None,
          seeds: int, n_keypoints: int | None, profile: str | None, planner_opts: tuple[str, ...],
          validate_with: str, out_dir: str, plants: int, executor: str, workers: int,
          ray_address: str | None, resume: bool, progress: bool) -> None:  # fmt: skip
    """Run the task suite (every task, subject, arm and trial with every planner) and write the
    leaderboard. Trials the robot cannot do as recorded are kept as infeasible outcomes."""
    from trajbench import registry
    from trajbench.executors import make_executor
    from trajbench.experiment import ExperimentConfig
    from trajbench.planner_options import parse_planner_options
    from trajbench.suite import SuiteConfig, run_suite, suite_tasks, write_leaderboard

    _require_replay(validate_with)
    selected = tuple(p.strip() for p in planners.split(","))
    registry.resolve(list(selected))
    experiment = ExperimentConfig(
        planners=selected, subjects=split_list(subjects), side=side, seeds=seeds,
        profile=profile, fit="record", planner_kwargs=parse_planner_options(planner_opts, selected),
    )  # fmt: skip
    config = SuiteConfig(dataset_dir, suite_tasks(tasks), experiment, n_keypoints)
    run_on = make_executor(executor, workers=workers, address=ray_address)
    validate = None if validate_with == "none" else validate_with
    if plants and validate != "mujoco":
        raise InputError("--plants replays on MuJoCo: use --validate mujoco", field="plants")
    outcome = run_suite(config, out_dir, executor=run_on, progress=progress, resume=resume,
                        validate=validate, plants=plants)  # fmt: skip
    experiments = outcome.experiments
    db = Path(out_dir) / "results.sqlite"
    md, csv = write_leaderboard(db, experiments, out_dir)
    click.echo(md.read_text(encoding="utf-8"))
    ids = ", ".join(f"{t} {e}" for t, e in experiments.items())
    click.echo(f"leaderboard: {md} and {csv}; results: {db} (experiments {ids})")
    if validate is not None:  # the leaderboard is written; the exit code says what is missing
        exit_if_failed(outcome.not_replayed, outcome.replayed,
                       f"runs could not be replayed on {validate}")  # fmt: skip


@main.command()
@click.argument("config_file", metavar="CONFIG", type=click.Path(dir_okay=False))
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False),
    default="reports/sweep",
    show_default=True,
    help="Results folder (one experiment a point).",
)
@executor_options
@progress_option
@handle_errors
def sweep(config_file: str, out_dir: str, executor: str, workers: int, ray_address: str | None,
          resume: bool, progress: bool) -> None:  # fmt: skip
    """Grid or random search over a planner's parameters (see docs/sweeps.md)."""
    from trajbench.executors import make_executor
    from trajbench.sweep import load_sweep, report, run_sweep

    config = load_sweep(config_file)
    results = run_sweep(
        config,
        out_dir,
        executor=make_executor(executor, workers=workers, address=ray_address),
        progress=progress,
        resume=resume,
    )
    text = report(config, results)
    (Path(out_dir) / "sweep.txt").write_text(text + "\n", encoding="utf-8")
    click.echo(text)
    empty = [r for r in results if r.n == 0]
    exit_if_failed(len(empty), len(results), "sweep points have no run with a result")


@main.command()
@click.argument("results", type=click.Path())
@click.option("--planners", default=None, help="Only these planners (comma-separated names).")
@experiment_option
@execution_options
@click.option(
    "--render/--no-render",
    default=True,
    show_default=True,
    help="Render the arm at the keypoints (MuJoCo).",
)
@click.option(
    "--myoarm",
    is_flag=True,
    default=False,
    help="Replay the plans on the musculoskeletal myoArm instead (trajbench[myo]).",
)
@progress_option
@click.option(
    "--report/--no-report",
    default=True,
    show_default=True,
    help="Rewrite report.html and report.md in the results folder with the executed motion.",
)
@units_option
@handle_errors
def validate(
    results: str,
    planners: str | None,
    experiment: int | None,
    mode: str,
    link: str | None,
    key_file: str | None,
    drive_opts: tuple[str, ...],
    plants: int,
    render: bool,
    myoarm: bool,
    progress: bool,
    report: bool,
    units: str,
) -> None:
    """Execute stored plans on the MuJoCo model (or over the link) and store the motion.

    Prints which mode ran and a tracking summary per planner; exits 1 when any run with a plan
    could not be validated.
    """
    from trajbench.metrics.catalogue import check_units

    check_units(units)
    source = "myoarm" if myoarm else "link" if link else "mujoco"
    if myoarm and link:
        raise InputError("--myoarm replays on the model: drop --link", field="link", value=link)
    drive = _drive_settings(drive_opts, source, mode)
    from trajbench.store import results_db
    from trajbench.validate.results import describe, tracking_summary, validate_results

    db = results_db(results)
    summary = validate_results(
        db,
        source=source,
        experiment_id=experiment,
        planners=split_list(planners),
        mode=mode,
        link=link,
        key_file=key_file,
        render=render,
        progress=progress,
        drive=drive,
        plants=plants,
    )
    click.echo(describe(summary))
    click.echo(tracking_summary(db, summary, units))  # per planner: mujoco/link or myoarm figures
    if report:
        from trajbench.report import write_report

        click.echo(f"report: {write_report(db, db.parent, summary.experiment_id, units=units)}")
    exit_if_failed(len(summary.failed), summary.attempted,
                   f"runs could not be validated on {summary.source}")  # fmt: skip


@main.command(name="train-ppo")
@dataset_options
@profile_option("Training budget (paper: Table 1, 3 seeds)")
@click.option(
    "--ablation",
    default="full",
    show_default=True,
    help="Table 4 reward: tracking, tracking+smooth+jerk, tracking+smooth+jerk+velocity, full.",
)
@click.option(
    "--sampling",
    type=click.Choice(["continuous", "random", "ordered"]),
    default=None,
    help="Algorithm 1's t ~ U(0, 1) (continuous), t drawn from the training grid (random), or "
    "a time-ordered rollout (default: the profile's).",
)
@click.option("--seed", type=int, default=0, show_default=True, help="Base seed.")
@click.option(
    "--out",
    "out_dir",
    type=click.Path(file_okay=False),
    default="reports/ppo",
    show_default=True,
    help="One folder a trial: models, trained.json, curve.csv.",
)
@planner_opt_option("A setting of the ppo planner (repeatable), as for `trajbench run`.",
                    metavar="ppo.KEY=VALUE")  # fmt: skip
@progress_option
@handle_errors
def train_ppo(dataset: str, subjects: str | None, side: str | None, n_keypoints: int,
              profile: str | None, ablation: str, sampling: str | None, seed: int, out_dir: str,
              planner_opts: tuple[str, ...], progress: bool) -> None:  # fmt: skip
    """Train the PPO policy on each trial without planning; save the models and curves."""
    import re

    from tqdm import tqdm

    from trajbench import registry
    from trajbench.experiment import ExperimentConfig, prepare_trials
    from trajbench.planner_options import parse_planner_options, resolve
    from trajbench.planners.ppo import train
    from trajbench.planners.ppo.settings import PPOSettings

    options = parse_planner_options(planner_opts, ("ppo",)).get("ppo", {})
    for name, value in (("ablation", ablation if ablation != "full" else None),
                        ("sampling", sampling)):  # fmt: skip
        if value is not None:
            if name in options:
                raise InputError(f"given twice: --{name} and --planner-opt ppo.{name}",
                                 field=f"ppo.{name}", value=options[name])  # fmt: skip
            options[name] = value
    settings = resolve(registry.spec("ppo"), profile=profile, overrides=options)
    assert isinstance(settings, PPOSettings)
    ppo_config = settings.ppo_config()
    config = ExperimentConfig(planners=("ppo",), dataset=dataset, subjects=split_list(subjects),
                              side=side, keypoints=n_keypoints)  # fmt: skip
    limits = config.limits
    trials = prepare_trials(config, limits)
    for trial in tqdm(trials, desc="training", unit="trial", disable=not progress):
        folder = Path(out_dir) / re.sub(r"[^A-Za-z0-9_.-]+", "_", trial.trial)
        trained = train(trial.keypoints, limits, config=ppo_config, seed=seed, out_dir=folder)
        info = trained.info()
        curve = info["training_curve"]
        (folder / "curve.csv").write_text(
            "episode,reward\n" + "".join(f"{i},{r}\n" for i, r in enumerate(curve)),
            encoding="utf-8",
        )
        click.echo(f"{trial.trial}: {info['train_time_s']:.1f} s, {info['env_steps']} steps, "
                   f"episode reward {curve[0]:.2f} -> {curve[-1]:.2f}; saved {folder}")  # fmt: skip


@main.group(name="list")
def list_() -> None:
    """List registered things."""


@list_.command(name="planners")
@click.option(
    "--settings",
    "settings_of",
    metavar="ID",
    default=None,
    help="Print every setting of one planner: type, unit, default and valid values.",
)
@handle_errors
def list_planners(settings_of: str | None) -> None:
    """List the registered planners (newest version of each), or one planner's settings."""
    from trajbench import registry

    if settings_of is not None:
        click.echo(_settings_table(registry.spec(settings_of)))
        return
    for spec in registry.specs(everything=True):
        extra = f"  [needs trajbench[{spec.extra}]]" if spec.extra else ""
        extra += "" if spec.in_all else "  (not in 'all')"
        extra += f"  [from {spec.distribution}]" if spec.distribution else ""
        click.echo(f"{spec.name:<22} {spec.id:<25} {spec.summary()}{extra}")


@list_.command(name="tasks")
@handle_errors
def list_tasks() -> None:
    """List the benchmark's tasks (versioned ids, usable as --dataset TASK_ID:DIR)."""
    from trajbench.data.adl import TASKS

    for task in TASKS.values():
        click.echo(f"{task.id:<26} {task.name:<14} {task.file_pattern:<32} {task.description}")


@list_.command(name="datasets")
@handle_errors
def list_datasets() -> None:
    """List the dataset kinds a --dataset spec may name (PREFIX:ARG), besides demo and paths."""
    from trajbench.data.datasets import DEMO_SPEC, TABLE_OPTIONS, dataset_kinds

    click.echo(f"{DEMO_SPEC:<22} the bundled synthetic drinking trials (3 subjects x 5 trials)")
    for kind in dataset_kinds():
        click.echo(f"{kind.prefix + ':ARG':<22} {kind.description}")
    click.echo(f"{'PATH[,KEY=VALUE]':<22} a UE-ADL file or folder, a .csv/.xlsx table or a .mot "
               f"file; table options: {', '.join(TABLE_OPTIONS)}")  # fmt: skip


def _settings_table(spec: Any) -> str:
    """Every setting of a planner as a text table (fields the id fixes marked)."""
    import textwrap

    rows = spec.settings_type().describe()
    notes = []
    for row in rows:
        if row["name"] in spec.kwargs:
            row["default"] = f"{spec.kwargs[row['name']]!r} (fixed by {spec.id})"
        if row["valid"].startswith("keys: "):  # a table of named numbers: its names below
            notes += textwrap.wrap(f"{row['name']}.KEY: {row['valid'][6:]}", width=96,
                                   initial_indent="  ", subsequent_indent="    ")  # fmt: skip
            row["valid"] = "table (below)"
    heads = ("name", "type", "unit", "default", "valid", "doc")
    widths = [max(len(h), *(len(r[h]) for r in rows)) for h in heads[:-1]]
    lines = [f"{spec.id}: settings (--planner-opt {spec.name}.NAME=VALUE)"]
    for r in [dict(zip(heads, heads, strict=True)), *rows]:
        cells = [r[h].ljust(w) for h, w in zip(heads, widths, strict=False)]
        lines.append("  ".join([*cells, r["doc"]]).rstrip())
    return "\n".join(lines + notes)


main.add_command(report_command)
main.add_command(check_planner_command)
main.add_command(explore_command)
main.add_command(check_command)
main.add_command(data_command)
data_command.add_command(feasibility_command)
main.add_command(robot_command)
for _ros_command in ros_commands:  # robot ros2, robot ros2-sim (trajbench[ros])
    robot_command.add_command(_ros_command)

if __name__ == "__main__":
    main()
