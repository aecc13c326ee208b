"""promp: a probabilistic movement primitive learned from the other trials of the same subject,
task and arm, conditioned on the planned trial's keypoints and duration.

Model (Paraschos et al. 2013; ``movement_primitives.promp``): per joint j, q_j(s) = φ(s)ᵀ w_j on
the phase s = t / T ∈ [0, 1], φ the n normalised Gaussian basis functions of the library; the
weights of the four joints, w ∈ R^{4n}, are Gaussian, w ~ N(μ, Σ), learned by the library's EM
(``ProMP.imitate``) from the demonstrations, each resampled onto ``phase_samples`` phases (a
ProMP is a distribution over the shape of the motion, not its speed).

Conditioning on the K keypoints y = (Q_{k,j}) at their phases s_k = t_k / T, with zero
observation noise, is one Gaussian update of all 4K constraints at once,
μ' = μ + Σ Φᵀ (Φ Σ Φᵀ)⁻¹ (y - Φ μ), Σ' = Σ - Σ Φᵀ (Φ Σ Φᵀ)⁻¹ Φ Σ, with Φ the 4K x 4n matrix of the
basis at the keypoints (the library's ``via_points`` conditions one keypoint after the other,
the same update in K steps). The plan is the conditioned mean on the output grid, of the trial's
duration; its spread, the standard deviation sqrt(φ(s)ᵀ Σ'_jj φ(s)) per joint and sample, is
stored as the run's ``promp_sd`` series (zero at the keypoints).

The update passes the keypoints exactly only if Φ Σ Φᵀ is invertible, which needs more weights
per joint than keypoints (n > K): with n <= K the library's ``via_points`` returns a mean that
misses the keypoints by orders of magnitude without an error, so this planner refuses such an
n with the reason, before any work. It never hands the library an array it must keep: the
library rescales the time array it is given to [0, 1] in place (``T /= np.max(T)`` in
``_rbfs_1d_sequence``, reached from ``imitate``, ``weights`` and ``mean_trajectory``), so every
call gets a fresh copy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from trajbench.errors import PlanFailure
from trajbench.planners.base import Planner, PlannerSettings, PlanOutput
from trajbench.planners.lfd.common import import_library, on_phase, output_grid
from trajbench.settings import setting
from trajbench.types import (
    KEYPOINTS_DATA,
    N_JOINTS,
    OTHER_TRIALS,
    Demonstrations,
    Keypoints,
    Limits,
    Status,
    Trajectory,
)

PROMP_KEYPOINT_TOL = 1e-9
"""Largest keypoint error [rad] of the conditioned mean at the keypoint phases; a larger one is
a failed conditioning (``solver_failed``), not a plan."""

REFINEMENTS = 2
"""Passes of iterative refinement of the conditioned mean: the update's round-off grows with the
condition number of Φ Σ Φᵀ (up to ~1e9 on UE-ADL), and one pass brings a miss of ~1e-9 rad back to
round-off of the keypoints themselves."""

MIN_DEMONSTRATIONS = 2
"""Fewest other trials a ProMP is learned from (a covariance needs two)."""

SPREAD_SERIES = "promp_sd"
"""The run's series of the conditioned standard deviation [rad], one a joint ``1``..``4``."""


AUTO_WEIGHTS = 0
"""``n_weights`` meaning K + 1. Every weight beyond the K that the keypoints fix is a degree of
freedom the few demonstrations (4 on UE-ADL) barely constrain, and the conditioned mean spends it
on wiggles: on reach-forward (K = 5) n = 25 gave 100-1600 times quintic's jerk cost and
2.6-5.0 deg RMSE to the recorded motion, n = 6 1.3-1.7 times and 0.6-0.9 deg
(``docs/planners.md``)."""


def weights_for(n_weights: int, n_keypoints: int) -> int:
    """The weights per joint: ``n_weights``, or K + 1 for :data:`AUTO_WEIGHTS`."""
    return n_keypoints + 1 if n_weights == AUTO_WEIGHTS else n_weights


@dataclass(frozen=True)
class ProMPSettings(PlannerSettings):
    """Settings of :class:`ProMPPlanner`.

    Attributes:
        dt: output sample period [s].
        n_weights: basis functions per joint n; must exceed the number of keypoints K; 0 (the
            default) takes n = K + 1, the fewest that pass the keypoints.
        phase_samples: phases each demonstration is resampled onto for learning.
        em_iterations: most EM iterations of ``ProMP.imitate``.
        em_min_delta: EM stops when the weight mean moves less than this.
    """

    owner: ClassVar[str] = "promp"
    n_weights: int = setting(AUTO_WEIGHTS, bounds=(0, 200),
                             doc="basis functions per joint, > K (0: K + 1)")  # fmt: skip
    phase_samples: int = setting(100, bounds=(10, 2000),
                                 doc="phases each demonstration is resampled onto")  # fmt: skip
    em_iterations: int = setting(1000, bounds=(1, 100000), doc="most EM iterations")
    em_min_delta: float = setting(1e-5, bounds=(0.0, 1.0),
                                  doc="EM stops when the weight mean moves less")  # fmt: skip


def weights_reason(n_weights: int, n_keypoints: int) -> str:
    """Why ``n_weights`` weights per joint cannot pass ``n_keypoints`` keypoints, or ``""``."""
    if n_weights > n_keypoints:
        return ""
    return (
        f"promp: {n_weights} weights per joint cannot pass {n_keypoints} keypoints: conditioning "
        f"on K keypoints needs more weights per joint than keypoints (n_weights >= "
        f"{n_keypoints + 1}), else the conditioned mean misses them; raise n_weights or use "
        "fewer keypoints"
    )


class ProMPPlanner(Planner):
    """ProMP learned leave-one-out from the other trials, conditioned on the keypoints.

    Args:
        settings: :class:`ProMPSettings` (or its fields as keyword overrides).
    """

    name: ClassVar[str] = "promp"
    enforced_limits: ClassVar[tuple[str, ...]] = ()
    keeps_duration: ClassVar[bool] = True
    Settings: ClassVar[type[PlannerSettings]] = ProMPSettings
    planned_from: ClassVar[tuple[str, ...]] = (KEYPOINTS_DATA, OTHER_TRIALS)

    def _plan(self, keypoints: Keypoints, limits: Limits, rng: np.random.Generator) -> PlanOutput:
        raise PlanFailure(Status.INVALID_INPUT, "promp learns from the other trials: none given")

    def learn(self, demonstrations: Demonstrations, n_weights: int) -> Any:
        """The library's ProMP of ``n_weights`` weights per joint learned from
        ``demonstrations.others`` (EM, ``ProMP.imitate``).

        Raises:
            PlanFailure: INVALID_INPUT with fewer than :data:`MIN_DEMONSTRATIONS` trials.
            MissingDependencyError: ``movement-primitives`` is not installed.
        """
        s = self.settings
        assert isinstance(s, ProMPSettings)
        others = demonstrations.others
        if len(others) < MIN_DEMONSTRATIONS:
            raise PlanFailure(
                Status.INVALID_INPUT,
                f"promp learns from at least {MIN_DEMONSTRATIONS} other trials of the same "
                f"subject, task and arm; {demonstrations.trial or 'the trial'} has {len(others)}",
            )
        promp = import_library("promp").ProMP(N_JOINTS, n_weights)
        phases = np.linspace(0.0, 1.0, s.phase_samples)
        ts = np.stack([phases.copy() for _ in others])  # the library rescales these in place
        ys = np.stack([on_phase(o, s.phase_samples) for o in others])
        promp.imitate(ts, ys, n_iter=s.em_iterations, min_delta=s.em_min_delta)
        return promp

    def _plan_demonstrated(
        self,
        keypoints: Keypoints,
        limits: Limits,
        rng: np.random.Generator,
        demonstrations: Demonstrations,
    ) -> PlanOutput:
        s = self.settings
        assert isinstance(s, ProMPSettings)
        n = weights_for(s.n_weights, keypoints.count)
        reason = weights_reason(n, keypoints.count)
        if reason:
            raise PlanFailure(Status.INVALID_INPUT, reason)
        promp = self.learn(demonstrations, n)
        mean, cov = np.asarray(promp.weight_mean, float), np.asarray(promp.weight_cov, float)
        phi_k = basis(promp, keypoints.t / keypoints.duration)  # (K, n)
        big = sla.block_diag(*[phi_k] * N_JOINTS)  # (4K, 4n), joint-major as the library's
        y = keypoints.q.T.ravel()
        gram = big @ cov @ big.T
        try:
            gain = sla.solve(gram, big @ cov, assume_a="sym").T  # Σ Φᵀ (Φ Σ Φᵀ)⁻¹
        except (sla.LinAlgError, ValueError) as exc:
            raise PlanFailure(Status.SOLVER_FAILED, f"promp: conditioning failed: {exc}") from None
        mean_c = mean + gain @ (y - big @ mean)
        for _ in range(REFINEMENTS):  # iterative refinement: round-off grows with cond(ΦΣΦᵀ)
            mean_c = mean_c + gain @ (y - big @ mean_c)
        cov_c = cov - gain @ big @ cov
        miss = float(np.abs(big @ mean_c - y).max())
        info: dict[str, Any] = {
            "demonstrations": [o.trial_id for o in demonstrations.others],
            "keypoint_error_model": miss,
            "gram_condition": float(np.linalg.cond(gram)),
        }
        if not miss <= PROMP_KEYPOINT_TOL:
            raise PlanFailure(
                Status.SOLVER_FAILED,
                f"promp: the conditioned mean misses a keypoint by {miss:.3g} rad "
                f"> {PROMP_KEYPOINT_TOL:g} (condition number of Φ Σ Φᵀ "
                f"{info['gram_condition']:.3g})",
                info,
            )
        grid = output_grid(keypoints.duration, self.dt)
        phi = basis(promp, grid / grid[-1])  # (N, n)
        info["n_weights"] = n
        q = np.stack([phi @ mean_c[j * n : (j + 1) * n] for j in range(N_JOINTS)], axis=1)
        info["joint_series"] = {SPREAD_SERIES: spread(phi, cov_c, n)}
        return PlanOutput(Trajectory(self.dt, q), info)


def basis(promp: Any, phases: NDArray[np.float64]) -> NDArray[np.float64]:
    """The library's normalised basis of one joint at ``phases`` in [0, 1], shape (M, n).

    The phases are appended with 1 and the library is given a fresh copy (it divides its time
    array by its maximum in place: with the 1, by 1).
    """
    padded = np.append(np.asarray(phases, dtype=np.float64), 1.0)
    return np.asarray(promp._rbfs_1d_sequence(padded).T[:-1], dtype=np.float64)


def spread(phi: NDArray[np.float64], cov: NDArray[np.float64], n: int) -> NDArray[np.float64]:
    """Standard deviation [rad] of each joint's conditioned distribution, shape (N, 4).

    Args:
        phi: the basis of one joint on the output grid, shape (N, n).
        cov: the conditioned weight covariance Σ', shape (4n, 4n), joint-major.
        n: weights per joint.
    """
    out = np.empty((phi.shape[0], N_JOINTS))
    for j in range(N_JOINTS):
        block = cov[j * n : (j + 1) * n, j * n : (j + 1) * n]
        out[:, j] = np.sqrt(np.maximum(np.einsum("ni,ij,nj->n", phi, block, phi), 0.0))
    return out
