"""Every setting of the PPO planner in one place: reward (eqs. 7-11, 16), environment
(eqs. 12-13, Algorithm 1), PPO (Table 1), the ``quick`` and ``paper`` profiles and the Table 4
reward ablation.

Two variants of the method (:data:`VARIANTS`): ``"paper"`` (the default) follows the printed
equations (:class:`PaperRewardConfig`, eq. 5's sign rule, eq. 14's rest ends), and
``"reconstructed"`` is the earlier reconstruction made before the equations were available
(:class:`RewardConfig`, a proportional eq. 5). ``docs/ppo.md`` gives every formula.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

from trajbench.errors import InputError

JOINT_STEP_MAX = 0.087
"""Largest joint correction per action [rad] (Algorithm 1: ±0.087 rad, about 5 degrees)."""

SAMPLING_MODES = ("continuous", "random", "ordered")
"""How an episode visits time: Algorithm 1 line 8's t ~ U(0, 1), t drawn from the training grid,
or a time-ordered rollout over the grid."""

LOOPS = ("batched", "stepwise")
"""Training loops: a whole rollout evaluated as one batch, or stable-baselines3's own loop that
steps the environment one interaction at a time (``docs/ppo.md`` §6)."""

VARIANTS = ("paper", "reconstructed")
"""The printed method (eqs. 5-16 as printed) and the earlier reconstruction."""

ANGLE_CLIPS = ("normalised", "radians", "range")
"""Readings of Algorithm 1 line 16's ±π/2 clip: on normalised angles (never binds inside the
range of motion), on angles in radians (cuts the elbow beyond 90°), or none; the range-of-motion
clip follows in every case."""

ALGORITHM1_BATCH = 128
"""Interactions per episode and per PPO update in Algorithm 1 (Table 1's batch size)."""

PAPER_EPOCHS = 4
"""Optimisation epochs per update of the batched ``paper`` profile (not in Table 1; our choice,
``docs/ppo.md`` §6)."""


def _check_constants(constants: object, prefix: str, positive: tuple[str, ...]) -> None:
    """Every field of the dataclass ``constants`` is >= 0, and those named in ``positive`` > 0.

    Raises:
        InputError: naming the field as ``prefix.name`` and its value.
    """
    for f in fields(constants):  # type: ignore[arg-type]
        value = getattr(constants, f.name)
        if not value >= 0:
            raise InputError(f"must be >= 0, got {value!r}", field=f"{prefix}.{f.name}")
    for name in positive:
        if getattr(constants, name) <= 0:
            raise InputError(f"must be > 0, got {getattr(constants, name)!r}",
                             field=f"{prefix}.{name}")  # fmt: skip


@dataclass(frozen=True)
class RewardConfig:
    """Weights and thresholds of the multi-objective reward (eq. 7 and its terms).

    Attributes:
        w_track: weight of R_track, the improved-L1 tracking term (eq. 8).
        w_hard: weight of R_key, the three-stage keypoint reward (eq. 11, the hard constraint).
        w_smooth: weight of R_smooth = exp(-(acc² + η|jerk|)) (eq. 9).
        w_jerk: weight of R_jerk, the squared-jerk penalty (eq. 7's jerk term).
        w_vel: weight of R_velocity, the piecewise velocity barrier (eq. 10); 0 also switches off
            the episode end on exceeding V_max.
        w_manip: weight of R_manip, the normalised Yoshikawa manipulability of the arm.
        w_energy: weight of R_energy, the acceleration-energy term (eq. 16).
        arrival_bonus: B(s), added once at the final keypoint when it is reached precisely
            (eq. 16); 0 switches it off.
        track_scale: error scale [rad] of R_track (errors are divided by it); the largest joint
            correction by default, so that R_track is in [-1, 0].
        track_delta: width of the quadratic zone of the improved L1 (smooth L1), in units of
            ``track_scale``.
        eta: η of eq. 9, weight of |jerk| against acc² (both normalised by the limits).
        key_hit_tol: stage-1 threshold of eq. 11 [rad]: a keypoint within it earns +key_hit.
        key_near_tol: stage-2 threshold [rad]: between the two thresholds the reward falls
            linearly from +key_hit to 0; beyond it, stage 3 gives -key_miss.
        key_hit: stage-1 reward.
        key_miss: stage-3 penalty (positive number, subtracted).
        arrival_tol: largest error [rad] of every joint at the final keypoint for B(s).
        velocity_penalty: the finite stand-in for eq. 10's -∞ branch (positive, subtracted).
    """

    w_track: float = 1.0
    w_hard: float = 1.0
    w_smooth: float = 0.5
    w_jerk: float = 0.5
    w_vel: float = 1.0
    w_manip: float = 0.1
    w_energy: float = 0.1
    arrival_bonus: float = 2.0
    track_scale: float = JOINT_STEP_MAX
    track_delta: float = 0.1
    eta: float = 1.0
    key_hit_tol: float = 0.01
    key_near_tol: float = 0.05
    key_hit: float = 1.0
    key_miss: float = 1.0
    arrival_tol: float = 0.005
    velocity_penalty: float = 50.0

    def __post_init__(self) -> None:
        _check_constants(self, "reward", ("track_scale", "track_delta", "key_hit_tol",
                                          "arrival_tol"))  # fmt: skip
        if not self.key_near_tol > self.key_hit_tol:
            raise InputError(
                f"key_near_tol {self.key_near_tol} must exceed key_hit_tol {self.key_hit_tol}",
                field="reward.key_near_tol",
            )


@dataclass(frozen=True)
class PaperRewardConfig:
    """Constants of the printed reward, eq. 7 = eqs. 8-11 plus eq. 16's arrival bonus.

    The paper prints the forms but not the constants; ``docs/ppo.md`` §3 gives each value's
    reason and the sensitivity of the results to it.

    Attributes:
        w_track: w_1 of eq. 7, weight of R_track (0 switches it off).
        w_smooth: w_2, weight of R_smooth.
        w_velocity: w_3, weight of R_velocity; 0 also switches off the episode end on V_max.
        w_key: w_4, weight of R_key.
        alpha1: α₁ of eq. 8 [1/rad]: R_track = α₁ (1 - mean |q - q_ref|).
        alpha2: α₂ of eq. 9, the largest R_smooth.
        lam: λ of eq. 9 [s⁴/rad²]: R_smooth = α₂ exp(-λ mean(q̈² + η |q⃛|)).
        eta: η of eq. 9 [rad/s], weight of |jerk| against acceleration².
        alpha3: α₃ of eq. 10, R_velocity below V_safe.
        beta: β of eq. 10 [s/rad], slope of R_velocity between V_safe and V_max.
        v_safe_scale: V_safe as a multiple of the mean of the limits' per-joint V_safe.
        v_max_scale: V_max as a multiple of the mean of the limits' per-joint V_max.
        velocity_penalty: the finite stand-in for eq. 10's -∞ (positive, subtracted).
        gamma1: γ₁ of eq. 11, the Gaussian zone's peak.
        k1: k₁ of eq. 11 [1/rad²], the Gaussian zone's width.
        gamma2: γ₂ of eq. 11, the transition zone's reward.
        gamma3: γ₃ of eq. 11 [1/rad²], the quadratic penalty's weight.
        delta1: δ₁ of eq. 11 [rad], the Gaussian zone's edge (the keypoint goal).
        delta2: δ₂ of eq. 11 [rad], the transition zone's edge.
        arrival_bonus: B(s) of eq. 16 at the final keypoint; 0 switches it off.
        arrival_tol: largest joint error [rad] at the final keypoint for B(s).
    """

    w_track: float = 1.0
    w_smooth: float = 1.0
    w_velocity: float = 1.0
    w_key: float = 1.0
    alpha1: float = 10.0
    alpha2: float = 1.0
    lam: float = 0.1
    eta: float = 0.1
    alpha3: float = 1.0
    beta: float = 1.0
    v_safe_scale: float = 1.0
    v_max_scale: float = 1.0
    velocity_penalty: float = 50.0
    gamma1: float = 1.0
    k1: float = 2000.0
    gamma2: float = 0.5
    gamma3: float = 100.0
    delta1: float = 0.01
    delta2: float = 0.05
    arrival_bonus: float = 2.0
    arrival_tol: float = 0.005

    def __post_init__(self) -> None:
        _check_constants(self, "paper_reward", ("delta1", "arrival_tol", "v_max_scale"))
        if not self.delta2 > self.delta1:
            raise InputError(
                f"delta2 {self.delta2} must exceed delta1 {self.delta1}",
                field="paper_reward.delta2",
            )


@dataclass(frozen=True)
class EnvConfig:
    """The Markov decision process (eqs. 12-13, Algorithm 1).

    Attributes:
        sampling: ``"continuous"`` (Algorithm 1 line 8: each step draws τ ~ U(0, 1)),
            ``"random"`` (each step draws a training-grid point at random) or ``"ordered"``
            (each episode walks the grid from t = 0 to the end).
        include_velocity: add the reference's angular velocities to the state (§2.3's option).
        substeps: training-grid intervals between consecutive keypoints (every keypoint lies on
            the grid).
        time_step_max: largest time correction per action, in normalised time (t / duration).
        joint_step_max: largest joint correction per action [rad] (±0.087 in Algorithm 1).
        episode_length: interactions of a random-t episode before it is truncated; None
            means the training-grid size M. A time-ordered episode is always one pass over the
            grid, so ``"ordered"`` does not use it.
        angle_amp: Amp_angle of Algorithm 1 line 15 [rad per action unit]: Δθ = clip(a ·
            angle_amp, ±joint_step_max); None means ``joint_step_max``.
        angle_clip: the reading of line 16's ±π/2 clip (:data:`ANGLE_CLIPS`).
        rest_ends: eq. 14: the reference is the quintic spline with zero velocity and
            acceleration at both ends, and the correction fades in over the first keypoint
            interval and out over the last, so that the corrected trajectory keeps them.
    """

    sampling: str = "random"
    include_velocity: bool = False
    substeps: int = 4
    time_step_max: float = 0.01
    joint_step_max: float = JOINT_STEP_MAX
    episode_length: int | None = None
    angle_amp: float | None = None
    angle_clip: str = "normalised"
    rest_ends: bool = True

    @property
    def amp_angle(self) -> float:
        """Amp_angle [rad per action unit] (``angle_amp``, else ``joint_step_max``)."""
        return self.joint_step_max if self.angle_amp is None else float(self.angle_amp)

    def __post_init__(self) -> None:
        if self.angle_clip not in ANGLE_CLIPS:
            raise InputError(
                f"unknown angle_clip {self.angle_clip!r}; valid: {ANGLE_CLIPS}",
                field="env.angle_clip",
                value=self.angle_clip,
            )
        if self.angle_amp is not None and not self.angle_amp > 0:
            raise InputError(f"must be None or > 0, got {self.angle_amp!r}", field="env.angle_amp")
        if self.sampling not in SAMPLING_MODES:
            raise InputError(
                f"unknown sampling {self.sampling!r}; valid: {SAMPLING_MODES}", field="env.sampling"
            )
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise InputError(
                f"must be an integer >= 1, got {self.substeps!r}", field="env.substeps"
            )
        if not 0 <= self.time_step_max <= 1:
            raise InputError(
                f"must be in [0, 1], got {self.time_step_max!r}", field="env.time_step_max"
            )
        if not self.joint_step_max > 0:
            raise InputError(
                f"must be > 0, got {self.joint_step_max!r}", field="env.joint_step_max"
            )
        if self.episode_length is not None and not (
            isinstance(self.episode_length, int) and self.episode_length >= 1
        ):
            raise InputError(
                f"must be None or an integer >= 1, got {self.episode_length!r}",
                field="env.episode_length",
            )


@dataclass(frozen=True)
class PPOHyperparameters:
    """PPO settings (Table 1) and the training budget.

    Attributes:
        net_arch: hidden layer sizes of the actor and of the critic.
        activation: ``"relu"`` (Table 1) or ``"tanh"``.
        learning_rate: initial Adam learning rate.
        lr_decay: factor applied every ``lr_decay_episodes`` episodes (0.95: 5 % decay).
        lr_decay_episodes: episodes between two decays.
        gamma: discount γ.
        gae_lambda: GAE λ.
        clip_range: PPO clip ε.
        ent_coef: initial entropy coefficient β (eq. 5 then adapts it; eq. 15's weight).
        target_entropy_per_dim: target policy entropy per action dimension [nats] (eq. 5).
        ent_adapt_rate: α of eq. 5. The paper variant: β ← β·exp(-α sign(H - H_target)); the
            reconstructed one: β ← β·exp(-α (H - H_target)); after every rollout.
        ent_coef_bounds: (min, max) of β.
        log_std_init: the trainable base of log σ (eq. 6), in normalised action units.
        log_std_bounds: (min, max) clamp of the state-dependent log σ.
        batch_size: minibatch size.
        n_steps: environment steps per rollout (one PPO update each).
        n_epochs: optimisation epochs per rollout.
        episodes: training budget per seed, in finished episodes (Algorithm 1's episodes when
            ``n_steps`` equals the episode length: then one PPO update per episode).
        seeds: independently trained seeds (seed, seed + 1, ...); the best is planned with.
        loop: ``"batched"`` (each rollout evaluated as one batch: one network call on the
            training grid, one NumPy call for the rewards) or ``"stepwise"`` (stable-baselines3's
            own rollout loop, one environment step and one network call per interaction).
        fused_adam: use Adam's fused CPU kernel (the same update rule in fewer kernel calls).
        stacked_update: in the batched loop, the seeds' PPO updates as one step over stacked
            networks (``stacked.py``: stable-baselines3's ``PPO.train`` rule, batched matrix
            products); False: ``PPO.train`` of each seed in turn.
    """

    net_arch: tuple[int, ...] = (256, 256)
    activation: str = "relu"
    learning_rate: float = 3e-4
    lr_decay: float = 0.95
    lr_decay_episodes: int = 200
    gamma: float = 0.98
    gae_lambda: float = 0.95
    clip_range: float = 0.1
    ent_coef: float = 0.01
    target_entropy_per_dim: float = -1.0
    ent_adapt_rate: float = 0.05
    ent_coef_bounds: tuple[float, float] = (1e-4, 0.1)
    log_std_init: float = -1.0
    log_std_bounds: tuple[float, float] = (-5.0, 1.0)
    batch_size: int = 128
    n_steps: int = 1024
    n_epochs: int = 10
    episodes: int = 1000
    seeds: int = 3
    loop: str = "batched"
    fused_adam: bool = False
    stacked_update: bool = True

    def __post_init__(self) -> None:
        if self.loop not in LOOPS:
            raise InputError(f"unknown loop {self.loop!r}; valid: {LOOPS}", field="ppo.loop")
        if self.activation not in ("relu", "tanh"):
            raise InputError(
                f"unknown activation {self.activation!r}; valid: relu, tanh", field="ppo.activation"
            )
        for name in ("batch_size", "n_steps", "n_epochs", "episodes", "seeds", "lr_decay_episodes"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise InputError(f"must be an integer >= 1, got {value!r}", field=f"ppo.{name}")
        if self.batch_size > self.n_steps:
            raise InputError(
                f"batch_size {self.batch_size} exceeds n_steps {self.n_steps}",
                field="ppo.batch_size",
            )
        if not 0 < self.lr_decay <= 1:
            raise InputError(f"must be in (0, 1], got {self.lr_decay!r}", field="ppo.lr_decay")
        object.__setattr__(self, "net_arch", tuple(int(n) for n in self.net_arch))
        object.__setattr__(self, "ent_coef_bounds", tuple(float(v) for v in self.ent_coef_bounds))
        object.__setattr__(self, "log_std_bounds", tuple(float(v) for v in self.log_std_bounds))


@dataclass(frozen=True)
class PPOConfig:
    """Everything one training run needs.

    Attributes:
        reward: the reward weights and thresholds.
        env: the decision process.
        ppo: the PPO hyperparameters and budget.
        profile: the profile this config came from (for the record).
        ablation: the Table 4 ablation this config came from (for the record).
    """

    reward: RewardConfig = field(default_factory=RewardConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    ppo: PPOHyperparameters = field(default_factory=PPOHyperparameters)
    profile: str = "custom"
    ablation: str = "full"
    variant: str = "paper"
    paper_reward: PaperRewardConfig = field(default_factory=PaperRewardConfig)

    def __post_init__(self) -> None:
        check_variant(self.variant)

    @property
    def keypoint_tolerance(self) -> float:
        """The keypoint accuracy the reward rewards [rad].

        ``paper``: δ₂, the edge of eq. 11's rewarded zones (the Gaussian zone up to δ₁, the
        constant γ₂ up to δ₂; beyond δ₂ the quadratic penalty). ``reconstructed``: ε₁.
        """
        if self.variant == "paper":
            return self.paper_reward.delta2
        return self.reward.key_hit_tol

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serialisable copy (tuples become lists)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PPOConfig:
        """The inverse of :meth:`to_dict`.

        A dictionary without ``variant`` was written before the variants existed: it is the
        reconstructed method, with its environment settings.

        Raises:
            InputError: on an unknown key or variant.
        """
        try:
            variant = str(data.get("variant", "reconstructed"))
            env = {**VARIANT_ENV.get(variant, {}), **data.get("env", {})}
            return cls(
                reward=RewardConfig(**data.get("reward", {})),
                env=EnvConfig(**env),
                ppo=PPOHyperparameters(**data.get("ppo", {})),
                profile=str(data.get("profile", "custom")),
                ablation=str(data.get("ablation", "full")),
                variant=variant,
                paper_reward=PaperRewardConfig(**data.get("paper_reward", {})),
            )
        except TypeError as exc:
            raise InputError(f"bad PPO config: {exc}", field="config") from None


def check_variant(variant: object) -> str:
    """``variant`` if it is one of :data:`VARIANTS`.

    Raises:
        InputError: naming the field ``variant`` and the value otherwise.
    """
    if variant not in VARIANTS:
        raise InputError(
            f"unknown PPO variant {variant!r}; valid: {VARIANTS}", field="variant", value=variant
        )
    return str(variant)


VARIANT_ENV: dict[str, dict[str, Any]] = {
    "paper": {"angle_clip": "normalised", "rest_ends": True},
    "reconstructed": {"angle_clip": "range", "rest_ends": False},
}
"""The environment settings each variant implies (line 16's clip, eq. 14's rest ends)."""

VARIANT_SAMPLING: dict[str, str] = {"paper": "continuous", "reconstructed": "random"}
"""The sampling a profile gives each variant: Algorithm 1's t ~ U(0, 1) for the printed method,
grid times for the reconstruction (as it was built and measured)."""


def with_variant(config: PPOConfig, variant: str) -> PPOConfig:
    """``config`` switched to ``variant``, with the environment settings that variant implies.

    Raises:
        InputError: on an unknown variant.
    """
    check_variant(variant)
    return replace(config, variant=variant, env=replace(config.env, **VARIANT_ENV[variant]))


_FULL = RewardConfig()

ABLATIONS: dict[str, RewardConfig] = {
    "tracking": replace(
        _FULL, w_smooth=0.0, w_jerk=0.0, w_vel=0.0, w_manip=0.0, w_energy=0.0, arrival_bonus=0.0
    ),
    "tracking+smooth+jerk": replace(_FULL, w_vel=0.0, w_manip=0.0, w_energy=0.0, arrival_bonus=0.0),
    "tracking+smooth+jerk+velocity": replace(_FULL, w_manip=0.0, w_energy=0.0, arrival_bonus=0.0),
    "full": _FULL,
}
"""Table 4's reward ablation. "tracking" keeps R_track and the keypoint term R_key (eqs. 8, 11);
each row adds terms; "full" adds manipulability, acceleration energy and B(s) (eq. 16)."""

_PAPER = PaperRewardConfig()

PAPER_ABLATIONS: dict[str, PaperRewardConfig] = {
    "tracking": replace(_PAPER, w_smooth=0.0, w_velocity=0.0, arrival_bonus=0.0),
    "tracking+smooth+jerk": replace(_PAPER, w_velocity=0.0, arrival_bonus=0.0),
    "tracking+smooth+jerk+velocity": replace(_PAPER, arrival_bonus=0.0),
    "full": _PAPER,
}
"""The same ablation of the printed reward: R_track and R_key, then R_smooth (whose exponent
holds the acceleration and jerk), then R_velocity, then B(s)."""

_STEPWISE = PPOHyperparameters(loop="stepwise")

STEPWISE_PROFILES: dict[str, PPOConfig] = {
    # Table 1's budget: 1000 episodes of the full grid, 3 seeds, rollouts of 1024 steps.
    "paper": PPOConfig(ppo=_STEPWISE, profile="paper"),
    "quick": PPOConfig(
        env=EnvConfig(substeps=2),
        ppo=replace(_STEPWISE, n_steps=256, n_epochs=4, episodes=60, seeds=1),
        profile="quick",
    ),
    "test": PPOConfig(
        env=EnvConfig(substeps=1),
        ppo=replace(_STEPWISE, n_steps=64, batch_size=32, n_epochs=1, episodes=4, seeds=1),
        profile="test",
    ),
}
"""The profiles with stable-baselines3's own one-interaction-at-a-time loop (``loop="stepwise"``):
episodes of M steps, several episodes per update."""

_BATCHED = PPOHyperparameters(
    n_steps=ALGORITHM1_BATCH, batch_size=ALGORITHM1_BATCH, n_epochs=PAPER_EPOCHS, fused_adam=True
)

PROFILES: dict[str, PPOConfig] = {
    # Algorithm 1 and Table 1: 1000 episodes of 128 random-t interactions, one PPO update after
    # each, 3 seeds.
    "paper": PPOConfig(
        env=EnvConfig(episode_length=ALGORITHM1_BATCH), ppo=_BATCHED, profile="paper"
    ),
    # A budget for `trajbench run --planners all` on the demo data (see docs/ppo.md for figures).
    "quick": PPOConfig(
        env=EnvConfig(substeps=2, episode_length=ALGORITHM1_BATCH),
        ppo=replace(_BATCHED, n_epochs=4, episodes=20, seeds=1),
        profile="quick",
    ),
    # A short real run for the test suites (the planner contract test): seconds, not minutes.
    "test": PPOConfig(
        env=EnvConfig(substeps=1, episode_length=32),
        ppo=replace(_BATCHED, n_steps=32, batch_size=32, n_epochs=1, episodes=4, seeds=1),
        profile="test",
    ),
}
"""Named budgets: ``quick`` (the default), ``paper`` and ``test`` (a few seconds, for tests), all
with the batched loop; :data:`STEPWISE_PROFILES` holds the same names for the stepwise loop."""


def make_config(
    profile: str = "quick",
    ablation: str = "full",
    *,
    loop: str = "batched",
    variant: str = "paper",
    **env_overrides: Any,
) -> PPOConfig:
    """The config of a profile with a Table 4 ablation's reward.

    Args:
        profile: a key of :data:`PROFILES`.
        ablation: a key of :data:`ABLATIONS`.
        loop: ``"batched"`` (:data:`PROFILES`) or ``"stepwise"`` (:data:`STEPWISE_PROFILES`).
        variant: ``"paper"`` (the printed equations) or ``"reconstructed"`` (:data:`VARIANTS`).
        **env_overrides: fields of :class:`EnvConfig` to change (e.g. ``sampling="ordered"``),
            applied after the variant's own environment settings.

    Raises:
        InputError: on an unknown profile, ablation, loop, variant or field.
    """
    check_variant(variant)
    if loop not in LOOPS:
        raise InputError(f"unknown loop {loop!r}; valid: {LOOPS}", field="loop")
    if profile not in PROFILES:
        raise InputError(
            f"unknown PPO profile {profile!r}; valid: {sorted(PROFILES)}", field="profile"
        )
    if ablation not in ABLATIONS:
        raise InputError(
            f"unknown PPO ablation {ablation!r}; valid: {sorted(ABLATIONS)}", field="ablation"
        )
    base = (PROFILES if loop == "batched" else STEPWISE_PROFILES)[profile]
    try:
        env = replace(base.env, **{"sampling": VARIANT_SAMPLING[variant], **VARIANT_ENV[variant],
                                   **env_overrides})  # fmt: skip
    except TypeError as exc:
        raise InputError(f"bad environment option: {exc}", field="env") from None
    return replace(base, reward=ABLATIONS[ablation], env=env, ablation=ablation, variant=variant,
                   paper_reward=PAPER_ABLATIONS[ablation])  # fmt: skip
