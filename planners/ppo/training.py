"""One seed in stable-baselines3's own loop; the trained policy as a trajectory, saved and loaded.

:class:`TrainedPolicy` holds ``config.ppo.seeds`` independent seeds (seed, seed + 1, ...) and
plans with the one whose deterministic policy earns the highest return on a time-ordered pass
over the training grid. Training runs with one torch thread and deterministic algorithms, so
the same seed gives the same policy and the same trajectory.
"""

from __future__ import annotations

import contextlib
import json
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from numpy.typing import NDArray
from stable_baselines3 import PPO
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv
from torch import nn

from trajbench.curves import uniform_grid
from trajbench.errors import InputError
from trajbench.planners.ppo.batch_env import BatchedCorrectionEnv, table_actions
from trajbench.planners.ppo.callbacks import EpisodeStepDecay, TrainingMonitor
from trajbench.planners.ppo.config import PPOConfig
from trajbench.planners.ppo.env import TrajectoryCorrectionEnv
from trajbench.planners.ppo.kinematics import ArmLengths
from trajbench.planners.ppo.policy import StateDependentStdPolicy
from trajbench.planners.ppo.reference import NormalisedReference, apply_action
from trajbench.planners.ppo.reward import ACTION_DIM, RewardFactory
from trajbench.types import Keypoints, Limits, Trajectory

PPO_REWARD_PROGRESS = "ppo_episode_reward"
"""The progress series of a PPO run's episode rewards (Fig. 8), one a seed."""

MANIFEST = "trained.json"
"""File name of a saved policy's description inside its folder."""

ADAM_EPS = 1e-5
"""Adam's ε, stable-baselines3's default for PPO (kept when the fused kernel is asked for)."""

_ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh}


@contextlib.contextmanager
def deterministic_torch() -> Iterator[None]:
    """One torch thread and deterministic algorithms inside the block (restored after)."""
    threads = th.get_num_threads()
    was_deterministic = th.are_deterministic_algorithms_enabled()
    th.set_num_threads(1)
    th.use_deterministic_algorithms(True)
    try:
        yield
    finally:
        th.use_deterministic_algorithms(was_deterministic)
        th.set_num_threads(threads)


@dataclass
class SeedRun:
    """One trained seed.

    Attributes:
        seed: the integer seed.
        model: the trained SB3 model.
        curve: reward of every training episode (Fig. 8).
        eval_return: return of the deterministic policy on a time-ordered pass.
        env_steps: environment steps taken in training.
        train_time_s: wall time of training [s].
        entropy: mean policy entropy after each rollout [nats].
        ent_coef: entropy coefficient after each rollout (eq. 5).
        losses: per loss (policy, value, entropy), its mean over each update's minibatches.
    """

    seed: int
    model: PPO
    curve: list[float]
    eval_return: float
    env_steps: int
    train_time_s: float
    entropy: list[float]
    ent_coef: list[float]
    losses: dict[str, list[float]] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """JSON-serialisable figures of the run (no model)."""
        return {
            "seed": self.seed,
            "curve": self.curve,
            "eval_return": self.eval_return,
            "env_steps": self.env_steps,
            "train_time_s": self.train_time_s,
            "entropy": self.entropy,
            "ent_coef": self.ent_coef,
            "losses": self.losses,
        }


def policy_actions(model: PPO, observations: NDArray) -> NDArray:
    """Deterministic actions (the Gaussian's mean, clipped to [-1, 1]), shape (N, 5).

    Args:
        model: a trained model.
        observations: states, shape (N, obs_dim).
    """
    with deterministic_torch():
        actions, _ = model.predict(observations, deterministic=True)
    return np.asarray(actions, dtype=float)


def policy_trajectory(
    model: PPO, reference: NormalisedReference, config: PPOConfig, dt: float
) -> Trajectory:
    """The deterministic policy evaluated on the uniform grid of period ``dt`` [s].

    The grid covers the human's duration (the last sample is clamped onto it, as the other
    planners do).

    Args:
        model: a trained model.
        reference: the trial's normalised reference.
        config: the config the model was trained with (its environment settings).
        dt: output sample period [s].

    Returns:
        The trajectory, joint angles [rad] of shape (N, 4).
    """
    grid = np.minimum(uniform_grid(reference.duration, dt), reference.duration)
    tau = grid / reference.duration
    obs = reference.observations(tau, config.env.include_velocity)
    _, q = apply_action(reference, tau, policy_actions(model, obs), config.env)
    return Trajectory(dt, velocity_projection(q, dt, reference.limits.v_max))


def velocity_projection(q: NDArray, dt: float, v_max: NDArray) -> NDArray:
    """The samples ``q`` with every step |q[i+1] − q[i]| ≤ V_max·dt: V_max by construction.

    Algorithm 1 clips the time and the angles, not the speed; eq. 10 only penalises speeds above
    V_max in training, so the deterministic policy can still exceed it. This final projection
    changes a joint only where one of its steps is too long. It clips the steps once forward
    from the first sample (the joint lags behind the plan and catches up) and once backward from
    the last (it leads), and takes the mean of the two, which also keeps every step within the
    bound (the set is convex), splits the change before and after the fast stretch, and stays
    within the range the joint's samples span. Then every central difference, the velocity the
    checks take, is at most V_max.

    Args:
        q: joint angles [rad], shape (N, 4).
        dt: sample period [s].
        v_max: velocity limit per joint [rad/s], shape (4,).

    Returns:
        The projected angles [rad], shape (N, 4); ``q`` itself when no step is too long.
    """
    step = np.asarray(v_max, dtype=float) * dt
    fast = np.abs(np.diff(q, axis=0)) > step
    if not fast.any():
        return q
    out = np.array(q, dtype=float)
    for j in np.flatnonzero(fast.any(axis=0)):
        forward, backward = np.empty(len(q)), np.empty(len(q))
        forward[0], backward[-1] = q[0, j], q[-1, j]
        for i in range(1, len(q)):
            forward[i] = forward[i - 1] + np.clip(q[i, j] - forward[i - 1], -step[j], step[j])
            k = len(q) - 1 - i
            backward[k] = backward[k + 1] + np.clip(q[k, j] - backward[k + 1], -step[j], step[j])
        out[:, j] = 0.5 * (forward + backward)
    return out


def ordered_problem(env: TrajectoryCorrectionEnv) -> TrajectoryCorrectionEnv:
    """The same trial and settings with time-ordered sampling (what the evaluation walks)."""
    if env.ordered:
        return env
    config = replace(env.config, env=replace(env.config.env, sampling="ordered"))
    return TrajectoryCorrectionEnv(
        env.reference.keypoints, env.reference.limits, config, env.arm, env.reward_factory
    )


def evaluation_returns(
    problems: Sequence[TrajectoryCorrectionEnv], models: Sequence[PPO]
) -> list[float]:
    """Return of each deterministic policy on one time-ordered pass over its trial's grid.

    All passes are computed as one batch (:class:`BatchedCorrectionEnv`); a pass ends at the end
    of the grid or where V_max ends it.

    Args:
        problems: the environment each model was trained in, one per model (may repeat).
        models: the trained models.
    """
    ordered: dict[int, TrajectoryCorrectionEnv] = {}
    for env in problems:
        ordered.setdefault(id(env), ordered_problem(env))
    copies = [ordered[id(env)] for env in problems]
    tables = [
        policy_actions(m, env.grid_observations) for m, env in zip(models, copies, strict=True)
    ]
    length = max(env.episode_length for env in copies)
    batch = BatchedCorrectionEnv(copies, [0] * len(copies))
    rollout = batch.run(length, table_actions(tables))
    returns = []
    for rewards, ended in zip(rollout.rewards, rollout.terminated, strict=True):
        last = int(np.argmax(ended)) if ended.any() else rewards.size - 1
        returns.append(float(rewards[: last + 1].sum()))
    return returns


def evaluation_return(env: TrajectoryCorrectionEnv, model: PPO) -> float:
    """Return of the deterministic policy on one time-ordered pass of ``env``'s grid."""
    return evaluation_returns([env], [model])[0]


def build_model(env: TrajectoryCorrectionEnv, config: PPOConfig, seed: int) -> tuple[PPO, Any]:
    """An untrained SB3 PPO with Table 1's settings and its learning-rate schedule.

    Args:
        env: the trial's environment (wrapped in a Monitor for the episode rewards).
        config: the PPO settings.
        seed: the integer seed given to SB3.
    """
    p = config.ppo
    schedule = EpisodeStepDecay(p.learning_rate, p.lr_decay, p.lr_decay_episodes)
    policy_kwargs: dict[str, Any] = {
        "net_arch": {"pi": list(p.net_arch), "vf": list(p.net_arch)},
        "activation_fn": _ACTIVATIONS[p.activation],
        "log_std_init": p.log_std_init,
        "log_std_bounds": p.log_std_bounds,
        "share_states": p.loop == "batched" and config.env.sampling != "continuous",
    }
    if p.fused_adam:
        policy_kwargs["optimizer_kwargs"] = {"eps": ADAM_EPS, "fused": True}
    vec_env = DummyVecEnv([lambda: Monitor(env)])
    model = PPO(
        StateDependentStdPolicy,
        vec_env,
        learning_rate=schedule,
        n_steps=p.n_steps,
        batch_size=p.batch_size,
        n_epochs=p.n_epochs,
        gamma=p.gamma,
        gae_lambda=p.gae_lambda,
        clip_range=p.clip_range,
        ent_coef=p.ent_coef,
        policy_kwargs=policy_kwargs,
        seed=seed,
        device="cpu",
        verbose=0,
    )
    return model, schedule


def train_seed(
    keypoints: Keypoints,
    limits: Limits,
    config: PPOConfig,
    seed: int,
    arm: ArmLengths,
    reward: RewardFactory | None = None,
) -> SeedRun:
    """Train one seed with stable-baselines3's own loop (``loop="stepwise"``) for
    ``config.ppo.episodes`` episodes (one torch thread, deterministic).

    Args:
        keypoints: the K x 4 keypoints [rad] and their times [s].
        limits: the joint limits.
        config: reward, environment and PPO settings.
        seed: the integer seed.
        arm: segment lengths of the manipulability term.
        reward: builds the trial's reward; None: the reward of ``config.variant``.
    """
    p = config.ppo
    with deterministic_torch():
        env = TrajectoryCorrectionEnv(keypoints, limits, config, arm, reward)
        model, schedule = build_model(env, config, seed)
        monitor = TrainingMonitor.for_settings(schedule, config, ACTION_DIM)
        start = time.perf_counter()
        # Episodes may end early (V_max): the callback stops at the episode budget.
        model.learn(total_timesteps=p.episodes * env.episode_length + p.n_steps, callback=monitor)
        elapsed = time.perf_counter() - start
        eval_return = evaluation_return(env, model)
    return SeedRun(
        seed=seed,
        model=model,
        curve=monitor.episode_rewards,
        eval_return=eval_return,
        env_steps=int(model.num_timesteps),
        train_time_s=elapsed,
        entropy=monitor.entropy_history,
        ent_coef=monitor.ent_coef_history,
        losses=monitor.losses(),
    )


class TrainedPolicy:
    """The trained seeds of one trial; plans with the best.

    Args:
        keypoints: the trial's keypoints.
        limits: the joint limits trained under.
        config: the training config.
        arm: segment lengths of the manipulability term.
        runs: the trained seeds.
    """

    def __init__(
        self,
        keypoints: Keypoints,
        limits: Limits,
        config: PPOConfig,
        arm: ArmLengths,
        runs: list[SeedRun],
    ) -> None:
        if not runs:
            raise InputError("a trained policy needs at least one seed", field="runs")
        self.keypoints = keypoints
        self.limits = limits
        self.config = config
        self.arm = arm
        self.runs = runs
        self.reference = NormalisedReference(
            keypoints, limits, config.env.substeps, config.env.rest_ends
        )
        self.selected = int(np.argmax([r.eval_return for r in runs]))

    @property
    def best(self) -> SeedRun:
        """The seed planned with (highest deterministic return)."""
        return self.runs[self.selected]

    def trajectory(self, dt: float, seed_index: int | None = None) -> Trajectory:
        """The deterministic policy's trajectory at period ``dt`` [s] (the best seed by default)."""
        run = self.best if seed_index is None else self.runs[seed_index]
        return policy_trajectory(run.model, self.reference, self.config, dt)

    def info(self) -> dict[str, Any]:
        """JSON-serialisable training record: curves per seed, the chosen seed, timings."""
        steps = sum(r.env_steps for r in self.runs)
        seconds = sum(r.train_time_s for r in self.runs)
        return {
            "training_curve": self.best.curve,
            "training_curves": {str(r.seed): r.curve for r in self.runs},
            "seeds": [r.seed for r in self.runs],
            "selected_seed": self.best.seed,
            "eval_returns": {str(r.seed): r.eval_return for r in self.runs},
            "env_steps": steps,
            "train_time_s": seconds,
            "env_steps_per_s": steps / seconds if seconds > 0 else float("nan"),
            "final_ent_coef": {str(r.seed): (r.ent_coef or [float("nan")])[-1] for r in self.runs},
            "profile": self.config.profile,
            "ablation": self.config.ablation,
            "variant": self.config.variant,
            "sampling": self.config.env.sampling,
            "loop": self.config.ppo.loop,
        }

    def progress(self) -> list[tuple[str, int, str, list[float]]]:
        """The progress series of every seed, for the store (:data:`~trajbench.tasks.ProgressRow`,
        values as lists, so that the plan's info stays JSON): ``ppo_episode_reward`` per episode
        and ``ppo_<loss>`` (:data:`~trajbench.planners.ppo.callbacks.LOSS_KEYS`) per update."""
        rows: list[tuple[str, int, str, list[float]]] = []
        for r in self.runs:
            rows.append((PPO_REWARD_PROGRESS, r.seed, "episode", [float(v) for v in r.curve]))
            rows += [(f"ppo_{name}", r.seed, "update", [float(v) for v in values])
                     for name, values in r.losses.items() if values]  # fmt: skip
        return rows

    def save(self, path: str | Path) -> Path:
        """Write the models (``seed_<n>.zip``) and ``trained.json`` into the folder ``path``."""
        folder = Path(path)
        folder.mkdir(parents=True, exist_ok=True)
        for run in self.runs:
            run.model.save(folder / f"seed_{run.seed}.zip")
        manifest = {
            "format": 1,
            "keypoints": {
                "t": self.keypoints.t.tolist(),
                "q": self.keypoints.q.tolist(),
                "source": self.keypoints.source,
            },
            "limits": {
                name: getattr(self.limits, name).tolist()
                for name in ("q_min", "q_max", "v_max", "a_max", "j_max", "v_safe")
            },
            "config": self.config.to_dict(),
            "arm": {"upper_arm": self.arm.upper_arm, "forearm": self.arm.forearm},
            "runs": [r.summary() for r in self.runs],
        }
        (folder / MANIFEST).write_text(json.dumps(manifest, indent=1), encoding="utf-8")
        return folder

    @classmethod
    def load(cls, path: str | Path) -> TrainedPolicy:
        """Read a folder written by :meth:`save`.

        Raises:
            InputError: when the folder or one of its files is missing or malformed.
        """
        folder = Path(path)
        manifest_path = folder / MANIFEST
        try:
            manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise InputError(
                f"no {MANIFEST} here; expected a folder written by TrainedPolicy.save",
                source=str(folder),
            ) from None
        except json.JSONDecodeError as exc:
            raise InputError(f"not valid JSON: {exc}", source=str(manifest_path)) from None
        try:
            kp = manifest["keypoints"]
            keypoints = Keypoints(kp["t"], kp["q"], kp.get("source", ""))
            limits = Limits(**manifest["limits"])
            config = PPOConfig.from_dict(manifest["config"])
            arm = ArmLengths(**manifest["arm"])
            summaries = manifest["runs"]
        except (KeyError, TypeError) as exc:
            raise InputError(f"malformed manifest: {exc!r}", source=str(manifest_path)) from None
        runs = []
        for s in summaries:
            zip_path = folder / f"seed_{s['seed']}.zip"
            if not zip_path.is_file():
                raise InputError("saved model missing", source=str(zip_path))
            with deterministic_torch():
                model = PPO.load(zip_path, device="cpu")
            runs.append(
                SeedRun(
                    seed=int(s["seed"]),
                    model=model,
                    curve=list(s["curve"]),
                    eval_return=float(s["eval_return"]),
                    env_steps=int(s["env_steps"]),
                    train_time_s=float(s["train_time_s"]),
                    entropy=list(s["entropy"]),
                    ent_coef=list(s["ent_coef"]),
                    losses={k: list(v) for k, v in s.get("losses", {}).items()},
                )
            )
        return cls(keypoints, limits, config, arm, runs)


def load(path: str | Path) -> TrainedPolicy:
    """Load a policy saved by :meth:`TrainedPolicy.save`."""
    return TrainedPolicy.load(path)
