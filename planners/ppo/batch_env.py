"""Many copies of the correction environment, each rollout computed as one batch.

:class:`BatchedCorrectionEnv` holds any number of copies of
:class:`~trajbench.planners.ppo.env.TrajectoryCorrectionEnv` (different trials, different seeds)
and computes ``n`` interactions of every copy at once. It reproduces, interaction for interaction,
what the one-at-a-time environment would do under stable-baselines3's automatic reset (the tests
check the rewards to 1e-12): the same times or grid points drawn from the same seeded generator,
the same episode ends, the same stored trajectory behind the derivatives.

Why a whole rollout can be one batch (``docs/ppo.md`` §2.1, §2.2): a state is the reference at a
drawn time and never depends on earlier actions, so the states of a rollout are known before any
action is taken, except where an episode ends early on V_max (after which the next state is a
reset state). The loop therefore evaluates everything for the rollout, finds the first early end
that it did not know of, re-derives the states after it, and repeats; each pass is a few NumPy
calls, and a rollout needs one pass more than it has early ends.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from gymnasium.utils import seeding
from numpy.typing import NDArray

from trajbench.errors import InputError
from trajbench.planners.ppo.env import TrajectoryCorrectionEnv
from trajbench.planners.ppo.reference import CENTRE, GHOSTS, apply_action
from trajbench.planners.ppo.reward import ACTION_DIM, Interactions
from trajbench.types import N_JOINTS

ActionFunction = Callable[[NDArray, NDArray], NDArray]
"""Maps the states of every interaction, given as the grid index (the nearest grid point under
continuous sampling), int (copies, n), and the normalised time τ, (copies, n), to its action,
(copies, n, 5).

Row c, column k is copy c's k-th interaction of the rollout, so a stochastic policy can add noise
drawn per interaction beforehand (the function is called once per pass, with the same noise)."""


def table_actions(tables: Sequence[NDArray]) -> ActionFunction:
    """The action function of deterministic policies given as tables over the grid (grid
    sampling: the state at a grid point is that point's).

    Args:
        tables: per copy, the action at every training-grid point, shape (M, 5).
    """

    def act(grid: NDArray, _: NDArray) -> NDArray:
        return np.stack([table[row] for table, row in zip(tables, grid, strict=True)])

    return act


@dataclass(frozen=True)
class Rollout:
    """``n`` interactions of every copy, arrays of leading shape (copies, n).

    Attributes:
        grid_index: training-grid index of each state (the nearest one under continuous
            sampling), int.
        tau: normalised time of each state.
        next_grid_index: the state :meth:`TrajectoryCorrectionEnv.step` returned (before an
            automatic reset): what a truncated episode is bootstrapped from.
        next_tau: that state's normalised time.
        actions: the actions as given by the action function (before clipping), shape (…, 5).
        rewards: the reward of each interaction.
        terminated: the episode ended (end of a time-ordered pass, or V_max).
        truncated: the episode reached its length (random sampling).
        episode_start: the interaction is the first of an episode (stable-baselines3's
            ``episode_starts``).
        terms: every unweighted reward term by name.
        tau_corrected: the corrected normalised times τ'.
        next_index: grid index of each copy's next state after the rollout, shape (copies,).
        next_state_tau: that state's normalised time, shape (copies,).
        done: whether each copy's last interaction ended its episode, shape (copies,).
        episode_rewards: per copy, the return of every episode that ended in this rollout.
        passes: how many passes the rollout needed (one more than its early ends).
    """

    grid_index: NDArray
    tau: NDArray
    next_grid_index: NDArray
    next_tau: NDArray
    actions: NDArray
    rewards: NDArray
    terminated: NDArray
    truncated: NDArray
    episode_start: NDArray
    terms: dict[str, NDArray]
    tau_corrected: NDArray
    next_index: NDArray
    next_state_tau: NDArray
    done: NDArray
    episode_rewards: list[list[float]]
    passes: int


@dataclass
class _Copy:
    """The state of one copy between rollouts (what the one-at-a-time env keeps)."""

    problem: TrajectoryCorrectionEnv
    rng: np.random.Generator
    stream: NDArray  # draws made ahead from rng (grid indices or times), in draw order
    pointer: int  # position in ``stream`` of the pending state's draw
    index: float  # the next state's draw: its grid index, or its τ under continuous sampling
    steps: int  # interactions so far in the open episode
    trajectory: NDArray  # padded stored trajectory of the open episode [rad], (M + 6, 4)
    start: bool  # the next interaction starts an episode
    episode_return: float


@dataclass(frozen=True)
class _Evaluated:
    """Rewards and corrected states of every interaction, leading shape (copies, n)."""

    total: NDArray
    terminal: NDArray
    tau_corrected: NDArray
    q: NDArray
    node_q: NDArray  # what each interaction wrote at its grid point [rad]
    terms: dict[str, NDArray]


@dataclass(frozen=True)
class _Plan:
    """The states and episode ends of one copy's rollout, given the early ends known so far."""

    grid_index: NDArray
    tau: NDArray
    next_grid_index: NDArray
    next_tau: NDArray
    episode_begin: NDArray  # rollout position where each interaction's episode began; -1: before
    ended: NDArray  # the interaction ends its episode
    terminated: NDArray
    truncated: NDArray
    pointer: int
    index: float
    steps: int


class BatchedCorrectionEnv:
    """Copies of :class:`TrajectoryCorrectionEnv` stepped a whole rollout at a time.

    Args:
        problems: one environment per copy, used for its definition (reference, stencils,
            reward, settings, states), never stepped. Copies of the same trial may share one
            object; their rewards are then computed in one call.
        seeds: the seed of each copy's generator (what ``reset(seed=...)`` would take).

    Raises:
        InputError: when the numbers of problems and seeds differ, or there are none.
    """

    def __init__(self, problems: Sequence[TrajectoryCorrectionEnv], seeds: Sequence[int]) -> None:
        if len(problems) != len(seeds) or not problems:
            raise InputError(
                f"need one seed per problem, got {len(problems)} problems, {len(seeds)} seeds",
                field="seeds",
            )
        self.problems = list(problems)
        self.seeds = [int(s) for s in seeds]
        groups: dict[int, list[int]] = {}
        for c, problem in enumerate(self.problems):
            groups.setdefault(id(problem), []).append(c)
        self._groups = list(groups.values())
        self._copies = [self._fresh(p, s) for p, s in zip(self.problems, self.seeds, strict=True)]

    @property
    def num_copies(self) -> int:
        """Number of copies."""
        return len(self.problems)

    def _fresh(self, problem: TrajectoryCorrectionEnv, seed: int) -> _Copy:
        rng, _ = seeding.np_random(seed)
        copy = _Copy(problem, rng, np.zeros(0), 0, 0.0, 0, problem.reference.padded(), True, 0.0)
        if problem.ordered:
            return copy
        self._ensure(copy, 1)
        copy.index = float(copy.stream[0])
        return copy

    def reset(self) -> None:
        """Every copy back to the state right after ``reset(seed=its seed)``."""
        self._copies = [self._fresh(p, s) for p, s in zip(self.problems, self.seeds, strict=True)]

    def pending_states(self) -> tuple[NDArray, NDArray]:
        """Each copy's next state: its grid index (the nearest one under continuous sampling),
        int, shape (copies,), and its normalised time, shape (copies,)."""
        states = [_states(c.problem, np.array([c.index])) for c in self._copies]
        return np.array([g[0] for g, _ in states]), np.array([t[0] for _, t in states])

    @staticmethod
    def _ensure(copy: _Copy, count: int) -> None:
        """Draw ahead so that ``count`` draws from the pointer on are in the stream.

        Draws in blocks: ``Generator.integers(M, size=k)`` and ``Generator.random(size=k)``
        give the same values as k single draws, which is what the one-at-a-time environment
        makes.
        """
        have = copy.stream.size - copy.pointer
        if have >= count:
            return
        size = max(count - have, 256)
        if copy.problem.continuous:
            more = copy.rng.random(size=size)
        else:
            more = copy.rng.integers(copy.problem.reference.size, size=size).astype(float)
        copy.stream = np.concatenate([copy.stream[copy.pointer :], more])
        copy.pointer = 0

    def _plan(self, copy: _Copy, n: int, early: set[int]) -> _Plan:
        """States and episode ends of ``n`` interactions when the early ends are ``early``."""
        problem = copy.problem
        size = problem.reference.size
        length = problem.episode_length
        draws = np.empty(n)  # each state's draw (see _Copy.index)
        next_draws = np.empty(n)
        begin = np.empty(n, dtype=np.int64)
        ended = np.zeros(n, dtype=bool)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        if not problem.ordered:
            self._ensure(copy, 2 * n + 2)
        stream, pointer, index, steps = copy.stream, copy.pointer, copy.index, copy.steps
        episode_at = -1
        for k in range(n):
            draws[k] = index
            begin[k] = episode_at
            steps += 1
            if problem.ordered:
                terminated[k] = k in early or index == size - 1
                next_draws[k] = min(index + 1, size - 1)
                index = 0.0 if terminated[k] else index + 1
            else:
                terminated[k] = k in early
                truncated[k] = steps >= length
                pointer += 1  # the step's own draw: the state it returns
                next_draws[k] = stream[pointer]
                if terminated[k] or truncated[k]:
                    pointer += 1  # the automatic reset draws again
                index = float(stream[pointer])
            ended[k] = terminated[k] or truncated[k]
            if ended[k]:
                steps, episode_at = 0, k + 1
        grid_index, tau = _states(problem, draws)
        next_index, next_tau = _states(problem, next_draws)
        return _Plan(grid_index, tau, next_index, next_tau, begin, ended, terminated, truncated,
                     pointer, index, steps)  # fmt: skip

    def run(self, n: int, act: ActionFunction) -> Rollout:
        """Take ``n`` interactions in every copy.

        Args:
            n: interactions per copy.
            act: the action of every interaction from its state (see
                :data:`ActionFunction`).

        Returns:
            The rollout; each copy's state moves on as ``n`` steps of the one-at-a-time
            environment (with automatic reset) would move it.
        """
        if n < 1:
            raise InputError(f"must be >= 1, got {n!r}", field="n")
        copies = self._copies
        early: list[set[int]] = [set() for _ in copies]
        settled = [0] * len(copies)
        passes = 0
        while True:
            passes += 1
            plans = [self._plan(c, n, e) for c, e in zip(copies, early, strict=True)]
            grid = np.stack([p.grid_index for p in plans])
            taus = np.stack([p.tau for p in plans])
            actions = np.asarray(act(grid, taus))
            if actions.shape != (len(copies), n, ACTION_DIM):
                raise InputError(
                    f"the action function returned shape {actions.shape}, expected "
                    f"{(len(copies), n, ACTION_DIM)}",
                    field="act",
                )
            result = self._evaluate(plans, grid, taus, actions)
            changed = False
            for c, plan in enumerate(plans):
                new = result.terminal[c] & ~plan.terminated
                hits = np.flatnonzero(new[settled[c] :])
                if hits.size:
                    k = settled[c] + int(hits[0])
                    early[c].add(k)
                    settled[c] = k + 1
                    changed = True
                else:
                    settled[c] = n
            if not changed:
                break
        return self._advance(plans, grid, actions, result, passes)

    def _evaluate(
        self, plans: list[_Plan], grid: NDArray, taus: NDArray, actions: NDArray
    ) -> _Evaluated:
        """Rewards of every interaction of every copy under the given plans (one call a trial)."""
        shape = grid.shape
        total = np.zeros(shape)
        terminal = np.zeros(shape, dtype=bool)
        tau_corrected = np.zeros(shape)
        q_all = np.zeros((*shape, N_JOINTS))
        node_all = np.zeros((*shape, N_JOINTS))
        terms: dict[str, NDArray] = {}
        for members in self._groups:
            problem = self._copies[members[0]].problem
            ref = problem.reference
            g = grid[members]
            a = np.clip(actions[members].astype(float), -1.0, 1.0)
            tau = taus[members]
            tau_new, q = apply_action(ref, tau.ravel(), a.reshape(-1, ACTION_DIM),
                                      problem.config.env)  # fmt: skip
            tau_new = tau_new.reshape(g.shape)
            q = q.reshape((*g.shape, N_JOINTS))
            reference_q, node_q = ref.held_correction(g, tau, q, problem.continuous)
            values = self._node_values(members, plans, g, q, node_q)
            vel, acc, jerk = np.moveaxis(problem.stencils.apply_nodes(g, values, tau), -2, 0)
            reward = problem.reward(
                Interactions(g, tau, tau_new, q, a, vel, acc, jerk, reference_q, node_q)
            )
            total[members], terminal[members] = reward.total, reward.terminal
            tau_corrected[members], q_all[members] = tau_new, q
            node_all[members] = node_q
            for name, value in reward.terms.items():
                terms.setdefault(name, np.zeros(shape))[members] = value
        return _Evaluated(total, terminal, tau_corrected, q_all, node_all, terms)

    def _node_values(
        self, members: list[int], plans: list[_Plan], g: NDArray, q: NDArray, node_q: NDArray
    ) -> NDArray:
        """The stored trajectory at each interaction's stencil nodes, shape (C, n, 6, 4).

        At interaction k a node holds the latest value written there in k's episode up to and
        including k; else, for the episode open when the rollout began, the stored trajectory
        carried over; else Q_ref (or the rest pose at a ghost). The centre node holds k's own
        corrected angles ``q`` (on the grid, the value k wrote there).
        """
        problem = self._copies[members[0]].problem
        nodes = problem.stencils.index[g]  # (C, n, 6) padded positions
        c_count, n = g.shape
        width = problem.reference.size + 2 * GHOSTS
        cc = np.arange(c_count)[:, None]
        rows = np.arange(n)[None, :]
        writes = np.full((c_count, n, width), -1, dtype=np.int64)
        writes[cc, rows, g + GHOSTS] = rows
        latest = np.maximum.accumulate(writes, axis=1)
        writer = np.take_along_axis(latest, nodes, axis=2)  # (C, n, 6)
        begin = np.stack([plans[c].episode_begin for c in members])[:, :, None]
        own = (writer >= 0) & (writer >= begin)
        carried = np.stack([self._copies[c].trajectory for c in members])  # (C, width, 4)
        base = np.where(
            (begin < 0)[..., None], carried[cc[..., None], nodes], problem.reference.padded()[nodes]
        )
        written = node_q[cc[..., None], np.maximum(writer, 0)]
        values = np.where(own[..., None], written, base)
        values[:, :, CENTRE] = q
        return values

    def _advance(
        self,
        plans: list[_Plan],
        grid: NDArray,
        actions: NDArray,
        result: _Evaluated,
        passes: int,
    ) -> Rollout:
        """Move every copy's state past the rollout and package it."""
        n = grid.shape[1]
        episode_rewards: list[list[float]] = []
        starts = np.zeros(grid.shape, dtype=bool)
        for c, (copy, plan) in enumerate(zip(self._copies, plans, strict=True)):
            starts[c, 0] = copy.start
            starts[c, 1:] = plan.ended[:-1]
            finished = []
            total = copy.episode_return
            for k in range(n):
                total += float(result.total[c, k])
                if plan.ended[k]:
                    finished.append(total)
                    total = 0.0
            episode_rewards.append(finished)
            copy.episode_return = total
            copy.trajectory = _open_trajectory(copy, plan, grid[c], result.node_q[c])
            copy.pointer, copy.index, copy.steps = plan.pointer, plan.index, plan.steps
            copy.start = bool(plan.ended[-1])
        pending_index, pending_tau = self.pending_states()
        return Rollout(
            grid_index=grid,
            tau=np.stack([p.tau for p in plans]),
            next_grid_index=np.stack([p.next_grid_index for p in plans]),
            next_tau=np.stack([p.next_tau for p in plans]),
            actions=actions,
            rewards=result.total,
            terminated=np.stack([p.terminated for p in plans]),
            truncated=np.stack([p.truncated for p in plans]),
            episode_start=starts,
            terms=result.terms,
            tau_corrected=result.tau_corrected,
            next_index=pending_index,
            next_state_tau=pending_tau,
            done=np.array([bool(p.ended[-1]) for p in plans]),
            episode_rewards=episode_rewards,
            passes=passes,
        )


def _open_trajectory(copy: _Copy, plan: _Plan, grid: NDArray, q: NDArray) -> NDArray:
    """The stored trajectory of the episode still open after the rollout, shape (M + 6, 4).

    Args:
        copy: the copy, as it was before the rollout.
        plan: its rollout's states and episode ends.
        grid: grid index of each interaction, shape (n,).
        q: what each interaction wrote at its grid point [rad], shape (n, 4).
    """
    ref = copy.problem.reference
    if plan.ended[-1]:
        return ref.padded()
    begin = int(plan.episode_begin[-1])
    trajectory = copy.trajectory.copy() if begin < 0 else ref.padded()
    k = np.arange(max(begin, 0), grid.size)[::-1]
    nodes, first = np.unique(grid[k], return_index=True)  # the latest write at each node
    trajectory[nodes + GHOSTS] = q[k[first]]
    return trajectory


def _states(problem: TrajectoryCorrectionEnv, draws: NDArray) -> tuple[NDArray, NDArray]:
    """The grid index (int) and normalised time of states given by their draws: a grid index,
    or under continuous sampling the time itself (its nearest grid point is the index)."""
    ref = problem.reference
    if problem.continuous:
        tau = np.asarray(draws, dtype=float)
        return ref.nearest_index(tau), tau
    grid = np.asarray(draws).astype(np.int64)
    return grid, ref.tau[grid]
