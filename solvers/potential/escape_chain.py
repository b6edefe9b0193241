"""The Markov chain of the information-roadmap escape (4.37)-(4.41), estimated by simulation.

A robot trapped at the local minimum ``q~_i`` samples a milestone ``m`` from ``f_q`` (4.29)
on the region ``Q`` around it. The milestone lies in ``g_j`` when the IP controller started
there converges into the C-target ``CT_j`` (absorption), and in ``h_l`` when it settles at
the local minimum ``q~_l`` (a transient state); the chain then samples again on the region
around ``q~_l``. So row ``i`` of ``M`` (4.37) is the law of where the closed loop converges
from a milestone drawn from ``f_q`` on ``Q`` centred at ``q~_i`` ((4.38)-(4.39)), ``B`` is its
block over the local minima (4.40) and, with ``C = (I - B)^-1``, ``c_i = sum_k C_(i,k)`` is the
expected number of visits to local minima, the start included, before absorption. Each
visit is followed by exactly one milestone draw, so ``c_i`` is also the expected number of
milestone draws up to and including the first one that leads to a C-target; ``c_i <=
1/(1 - gamma)`` with ``gamma`` the largest row sum of ``B`` (4.41), with equality when all
row sums are equal (e.g. one local minimum).

As in the proof, every milestone of ``Q`` is taken as reachable (the roadmap connects it; the
free part of ``Q`` is one connected set in the scenes of 5.1), so no connection test enters
the chain. Written by hand: no library estimates an absorbing chain from closed-loop runs.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from sensorplan.models.errors import InputError
from sensorplan.models.geometry import Workspace
from sensorplan.solvers.potential.controller import (ClosedLoop, ObstacleSlots, TargetFinder, goals_from, pack_points,
                                                      simulate)
from sensorplan.solvers.potential.roadmap import SamplingGrid, absorbing_chain, sampling_grid


@dataclass(frozen=True)
class Settling:
    """How a closed-loop run from a milestone is classified.

    ``chunk`` s are simulated at a time, at most ``t_max`` s; the robot has settled when it
    moved less than ``tolerance`` m over the last ``window`` s. Settled points closer than
    ``radius`` m to a known local minimum are that minimum (a flat valley of ``U`` lets the
    rest point drift by about 1 m).
    """

    chunk: float = 40.0
    t_max: float = 120.0
    window: float = 4.0
    tolerance: float = 0.1
    radius: float = 2.0


@dataclass(frozen=True)
class Convergence:
    """Where the IP controller goes from one milestone: ``target`` (-1: none), the final
    state ``end`` (4,), and whether it ``settled`` (False: still moving at ``t_max``)."""

    target: int
    end: np.ndarray
    settled: bool


#: Control period of the closed loop in every escape run (s): the 20 Hz loop of 5.1.
LOOP_DT = 0.05


def converge(loop: ClosedLoop, workspace: Workspace, q, settling: Settling = Settling()) -> Convergence:
    """Run the IP controller from the milestone ``q = [x, y, theta]`` at rest until it measures
    a target, settles, or ``settling.t_max`` s have passed.

    The milestone's own heading is kept: a milestone is a configuration ``(x, y, theta)`` of
    ``Q`` and the partition of (4.37) is by where the closed loop converges from it.
    """
    q = np.asarray(q, float)
    xi, beta = goals_from(workspace, loop.robot, q[:2])
    chi = np.r_[q[:3], 0.0]
    elapsed = 0.0
    dt = LOOP_DT
    steps = int(round(settling.window / dt))
    while True:
        tr = simulate(loop, workspace, chi, t_final=settling.chunk, dt=dt, xi=xi, beta=beta,
                      stop_when_measured=True)
        elapsed += settling.chunk
        if tr.measured:
            return Convergence(min(tr.measured, key=tr.measured.get), tr.chi[-1], True)
        moved = np.max(np.linalg.norm(tr.chi[-steps:, :2] - tr.chi[-1, :2], axis=1))
        if moved < settling.tolerance or elapsed >= settling.t_max:
            return Convergence(-1, tr.chi[-1], bool(moved < settling.tolerance))
        chi = tr.chi[-1]


def converge_all(loop: ClosedLoop, workspace: Workspace, qs, settling: Settling = Settling(),
                 batch: int = 64) -> list[Convergence]:
    """:func:`converge` from every milestone of ``qs`` (n, 3), the runs evaluated side by side.

    ``batch`` runs share one call of the closed loop mapped over its columns (CasADi ``map`` of
    :attr:`ClosedLoop.team`: the same code per column, so every run is bit for bit the run of
    :func:`converge`); a column whose run ends takes the next milestone. Each run keeps what one
    :func:`converge` keeps: its goals seen from its milestone, and per chunk of ``settling.chunk``
    s a fresh switching mode and obstacle selection.
    """
    if loop.n_others:
        raise InputError("loop", "converge_all runs single robots (a loop built with n_others = 0)")
    qs = np.asarray(qs, float).reshape(-1, 3)
    runs = _BatchedRuns(loop, workspace, settling, min(batch, len(qs)))
    return runs.run(qs) if len(qs) else []


class _BatchedRuns:
    """The columns of :func:`converge_all`: per column the state of one :func:`converge` call
    (step within its chunk, elapsed time, recent positions, obstacle selection, finder)."""

    def __init__(self, loop: ClosedLoop, workspace: Workspace, settling: Settling, width: int):
        self.loop, self.ws, self.settling, self.K = loop, workspace, settling, width
        self.dt = LOOP_DT
        self.n = int(round(settling.chunk / self.dt))
        self.window = int(round(settling.window / self.dt))
        f = loop.team.map(width)
        self._buffer, self._eval = f.buffer()
        self.inputs = {f.name_in(i): np.zeros(f.nnz_in(i)) for i in range(f.n_in())}
        self.outputs = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        for i in range(f.n_in()):
            self._buffer.set_arg(i, memoryview(self.inputs[f.name_in(i)]))
        for i, a in enumerate(self.outputs):
            self._buffer.set_res(i, memoryview(a))
        self.view = {name: a.reshape(width, -1) for name, a in self.inputs.items()}  # row = column of the map
        self.view["dt"][:] = self.dt
        self.view["V"][:] = workspace.values
        self.view["size"][:] = (workspace.width, workspace.height)
        self.view["active"][:] = 1.0  # a run stops at its first measurement
        self.finder = TargetFinder(workspace, loop.robot)

    def run(self, qs: np.ndarray) -> list[Convergence]:
        K, n, settling = self.K, self.n, self.settling
        results = [None] * len(qs)
        job = np.full(K, -1)  # milestone of each column (-1: idle)
        step = np.zeros(K, int)  # step within the column's chunk
        elapsed = np.zeros(K)
        chi = np.zeros((K, 4))
        positions = np.zeros((K, n + 1, 2))
        selector = ObstacleSlots(self.ws, self.loop)
        selected_at = np.full((K, 2), np.nan)  # where each column's obstacle selection was made (nan: none yet)
        chi_next, mode = self.outputs[0].reshape(K, 4), self.outputs[2].reshape(K, 1)
        finder = self.finder
        unclassified = np.ones(len(self.ws.targets))  # a run stops at its first measurement
        queue = iter(range(len(qs)))

        def start(c, state, q_index=None):  # a new converge call, or its next chunk
            if q_index is not None:
                job[c] = q_index
                xi, beta = goals_from(self.ws, self.loop.robot, qs[q_index, :2])
                self.view["xi"][c], self.view["beta"][c] = xi, beta
                self.view["dilated"][c] = pack_points(xi, self.loop.n_dilated)
                elapsed[c] = 0.0
            chi[c] = state
            step[c] = 0
            self.view["was_near"][c] = 0.0
            selected_at[c] = np.nan

        def next_job(c):
            k = next(queue, None)
            if k is None:
                job[c] = -1
            else:
                start(c, np.r_[qs[k, :3], 0.0], k)

        for c in range(K):
            next_job(c)
        while (running := np.flatnonzero(job >= 0)).size:
            self.view["chi"][:] = chi
            if self.ws.obstacles:  # ObstacleSlots.near, one cache per column
                stale = running[~(np.hypot(chi[running, 0] - selected_at[running, 0],
                                           chi[running, 1] - selected_at[running, 1]) < selector.reach / 2)]
                for c in stale:
                    self.view["slots"][c] = selector.select(chi[c])
                    selected_at[c] = chi[c, :2]
            else:
                self.view["slots"][running] = selector.empty
            self._eval()
            self.view["was_near"][:] = mode
            positions[running, step[running]] = chi[running, :2]
            near = finder.near(chi[running, :2])  # TargetFinder.seen of every column
            row_of = {c: k for k, c in enumerate(running.tolist())}
            events = running[near.any(axis=1) | (step[running] == n)]
            for c in events:
                seen = finder.seen_among(chi[c, :3], unclassified, near[row_of[c]])
                if seen:
                    results[job[c]] = Convergence(seen[0], chi[c].copy(), True)
                    next_job(c)
                elif step[c] == n:
                    elapsed[c] += settling.chunk
                    track = positions[c]
                    moved = np.max(np.linalg.norm(track[-self.window:] - track[-1], axis=1))
                    if moved < settling.tolerance or elapsed[c] >= settling.t_max:
                        results[job[c]] = Convergence(-1, chi[c].copy(), bool(moved < settling.tolerance))
                        next_job(c)
                    else:
                        start(c, chi[c].copy())
                else:
                    continue
                running = running[running != c]
            chi[running] = chi_next[running]
            step[running] += 1
        return results


@dataclass
class LocalMinima:
    """The local minima ``q~_l`` found so far; the first state that settled near a new one
    represents it (its row of (4.37) is sampled around that state)."""

    states: list
    radius: float = 2.0

    def index(self, chi, register: bool = True) -> int:
        """Index of the minimum within ``radius`` of ``chi`` (the nearest), registering a new
        one if there is none and ``register``; -1 if none and not ``register``."""
        if self.states:
            d = [np.linalg.norm(np.asarray(s[:2]) - np.asarray(chi[:2])) for s in self.states]
            k = int(np.argmin(d))
            if d[k] <= self.radius:
                return k
        if not register:
            return -1
        self.states.append(np.asarray(chi, float).copy())
        return len(self.states) - 1


def milestone_pdf(loop: ClosedLoop, workspace: Workspace, chi, half_width: float) -> SamplingGrid:
    """``f_q`` (4.29) on ``Q = chi[:2] +- half_width`` with the goals seen from ``chi``: the
    density the trapped robot samples from (the same call as :func:`roadmap.escape`)."""
    xi, _ = goals_from(workspace, loop.robot, np.asarray(chi)[:2])
    return sampling_grid(workspace, chi, half_width, xi, params=loop.params)


@dataclass
class ChainEstimate:
    """Monte Carlo estimate of the chain (4.37)-(4.40).

    ``counts[i, j]`` (n, m + n): of the milestones drawn around minimum ``i``, how many led to
    C-target ``j < m`` or to minimum ``j - m``; ``unsettled[i]``: how many of those in the
    ``h`` columns were still moving at ``t_max`` (assigned to the nearest known minimum, or
    to ``i``). ``minima`` (n, 4): the representative states ``q~_l``.
    """

    counts: np.ndarray
    minima: np.ndarray
    n_targets: int
    unsettled: np.ndarray = field(default_factory=lambda: np.zeros(0, int))

    @property
    def samples(self) -> np.ndarray:
        """Milestones drawn per row (n,)."""
        return self.counts.sum(axis=1)

    @property
    def M(self) -> np.ndarray:
        """Rows of (4.37) for the transient states: ``[A B]`` (n, m + n), rows sum to one."""
        return self.counts / self.samples[:, None]

    @property
    def A(self) -> np.ndarray:
        return self.M[:, :self.n_targets]

    @property
    def B(self) -> np.ndarray:
        return self.M[:, self.n_targets:]

    def chain(self) -> dict:
        """:func:`roadmap.absorbing_chain` of ``B``: ``C``, ``c``, ``gamma``, ``bound`` (4.40)-(4.41);
        ``c`` and ``bound`` are infinite when some row never reached a target."""
        B = self.B
        if np.max(B.sum(axis=1)) >= 1.0:
            n = len(B)
            return {"C": np.full((n, n), np.inf), "c": np.full(n, np.inf), "gamma": 1.0, "bound": np.inf}
        return absorbing_chain(B)

    def resample(self, rng: np.random.Generator, size: int) -> dict:
        """Parametric bootstrap: every row redrawn from its multinomial ``(samples_i, M_i)``;
        arrays (size,) of ``c_0`` (the start row), ``gamma`` and ``bound``."""
        n, m = len(self.counts), self.n_targets
        rows = np.stack([rng.multinomial(k, p, size=size) for k, p in zip(self.samples, self.M)], axis=1)
        B = rows[:, :, m:] / self.samples[None, :, None]
        gamma = B.sum(axis=2).max(axis=1)
        ok = gamma < 1.0
        c0 = np.full(size, np.inf)
        if ok.any():
            c0[ok] = np.linalg.solve(np.eye(n)[None] - B[ok], np.ones((ok.sum(), n, 1)))[:, 0, 0]
        with np.errstate(divide="ignore"):
            bound = np.where(ok, 1.0 / (1.0 - np.minimum(gamma, 1.0)), np.inf)
        return {"c0": c0, "gamma": gamma, "bound": bound}

    def to_json(self) -> str:
        return json.dumps({"counts": self.counts.tolist(), "minima": self.minima.tolist(),
                           "n_targets": self.n_targets, "unsettled": self.unsettled.tolist()})

    @classmethod
    def from_json(cls, text: str) -> "ChainEstimate":
        d = json.loads(text)
        return cls(np.array(d["counts"], int), np.array(d["minima"], float), int(d["n_targets"]),
                   np.array(d["unsettled"], int))


def estimate_chain(loop: ClosedLoop, workspace: Workspace, trapped_chi, rng: np.random.Generator,
                   samples_per_row: int, half_width: float = 12.0, settling: Settling = Settling(),
                   max_minima: int = 6) -> ChainEstimate:
    """Estimate ``[A B]`` of (4.40) row by row: ``samples_per_row`` milestones from ``f_q``
    around each local minimum, starting at ``trapped_chi`` (row 0) and adding a row for every
    new minimum the runs settle at (at most ``max_minima``)."""
    if samples_per_row < 1:
        raise InputError("samples_per_row", "must be >= 1")
    m = len(workspace.targets)
    minima = LocalMinima([np.asarray(trapped_chi, float)], settling.radius)
    rows, unsettled = [], []
    i = 0
    while i < len(minima.states):
        grid = milestone_pdf(loop, workspace, minima.states[i], half_width)
        row, moving = {}, 0
        for out in converge_all(loop, workspace, grid.sample(rng, samples_per_row), settling):
            if out.target >= 0:
                key = ("g", out.target)
            elif out.settled and len(minima.states) < max_minima:
                key = ("h", minima.index(out.end))
            else:
                k = minima.index(out.end, register=False)
                key = ("h", i if k < 0 else k)
                moving += not out.settled
            row[key] = row.get(key, 0) + 1
        rows.append(row)
        unsettled.append(moving)
        i += 1
    n = len(minima.states)
    counts = np.zeros((n, m + n), int)
    for i, row in enumerate(rows):
        for (kind, k), v in row.items():
            counts[i, k if kind == "g" else m + k] = v
    return ChainEstimate(counts, np.array(minima.states), m, np.array(unsettled, int))


@dataclass(frozen=True)
class Escape:
    """One run of the sampling chain: ``draws`` milestones up to and including the first
    that led to C-target ``target`` (-1: none within the cap), the local minima visited
    before each draw (indices into the estimate's minima, -1: not one of them)."""

    draws: int
    target: int
    visited: tuple


def draws_until_target(loop: ClosedLoop, workspace: Workspace, trapped_chi, rng: np.random.Generator,
                       half_width: float = 12.0, settling: Settling = Settling(), minima=None,
                       max_draws: int = 200, pdf=None) -> Escape:
    """Simulate the chain with the real closed loop: draw a milestone from ``f_q`` around the
    robot's current rest state, run the IP controller from it, and repeat from where it settles
    (the density is re-centred on the actual rest state, not on a representative ``q~_l``, so
    comparing the mean with ``c`` tests the Markov assumption of (4.37)). ``minima`` (a
    :class:`LocalMinima`, not modified) only labels the visits; ``pdf(chi) -> SamplingGrid``
    replaces :func:`milestone_pdf` (e.g. a memoised one)."""
    pdf = pdf or (lambda state: milestone_pdf(loop, workspace, state, half_width))
    chi = np.asarray(trapped_chi, float)
    visited = []
    for k in range(1, max_draws + 1):
        visited.append(-1 if minima is None else minima.index(chi, register=False))
        q = pdf(chi).sample(rng, 1)[0]
        out = converge(loop, workspace, q, settling)
        if out.target >= 0:
            return Escape(k, out.target, tuple(visited))
        chi = out.end
    return Escape(max_draws, -1, tuple(visited))
