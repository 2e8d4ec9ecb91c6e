"""An independent validator for multi-robot runs: it judges positions over time and nothing else.

Every planner test uses this module as its oracle, and offline analysis runs it on positions read back from
recordings, so it deliberately knows nothing about planners: it only sees ``trajectories[i][t]``, the cell
of robot ``i`` at time ``t``, the obstacle mask, and optionally the move model. All checks are vectorised
with numpy (grouping equal rows with a lexsort), so 40 robots x 500 steps take milliseconds.

Semantics (also in docs/validator.md):

* Time ``t`` runs over ``0..T`` with ``T + 1`` the length of the longest trajectory. A shorter trajectory
  is padded with its last cell: a robot that has arrived keeps occupying its goal.
* The *move* of robot ``i`` at step ``t + 1`` goes from ``p_i(t)`` to ``p_i(t + 1)``. State kinds
  (vertex, obstacle, out_of_bounds) report the time ``t`` of the state; move kinds (swap,
  diagonal_crossing, corner_cutting, jump) report ``t + 1``, the time the move completes.
* ``out_of_bounds``: a cell outside the mask, once per robot and time. Such a cell takes part in no other
  check (no vertex, obstacle, or any move into or out of it).
* ``vertex``: two or more robots on one cell at one time (``t = 0`` included: duplicate starts), once per
  (time, cell) with all robots involved.
* ``swap``: robots ``a != b`` with ``p_a(t) = p_b(t+1) != p_a(t+1) = p_b(t)``, once per pair. A jump can
  also be a swap. Rotations (4 robots round a 2x2 square) and follow-the-leader chains are not swaps.
* ``diagonal_crossing``: in the same step two unit diagonal moves along the two opposite diagonals of the
  same 2x2 square, in whatever directions, once per pair.
* ``obstacle``: a robot on an obstacle cell, once per robot and time.
* ``corner_cutting``: only when ``model.corner_cutting`` is False and ``model.connectivity == 8``: a unit
  diagonal move from ``(x, y)`` by ``(dx, dy)`` with ``(x + dx, y)`` or ``(x, y + dy)`` an obstacle.
* ``jump``: a move of Chebyshev length > 1, or a unit diagonal move when ``model.connectivity == 4`` (so
  under 4-connectivity a diagonal move is a jump, not also a corner cut).
* ``model=None`` means 8-connected moves with corner cutting not checked.

Collision kinds do not depend on the model: a diagonal crossing is reported even under 4-connectivity, in
addition to the two jumps.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Literal, TypeAlias

import numpy as np
import numpy.typing as npt

from mrd.grid import Cell
from mrd.moves import MoveModel

ViolationKind: TypeAlias = Literal[
    "vertex", "swap", "diagonal_crossing", "obstacle", "corner_cutting", "jump", "out_of_bounds"
]
VIOLATION_KINDS: tuple[ViolationKind, ...] = (
    "vertex",
    "swap",
    "diagonal_crossing",
    "obstacle",
    "corner_cutting",
    "jump",
    "out_of_bounds",
)
COLLISION_KINDS: tuple[ViolationKind, ...] = ("vertex", "swap", "diagonal_crossing")
CollisionKind: TypeAlias = Literal["vertex", "swap", "diagonal_crossing"]
_KIND_INDEX: dict[str, int] = {k: i for i, k in enumerate(VIOLATION_KINDS)}

IntArray: TypeAlias = npt.NDArray[np.int64]
BoolArray: TypeAlias = npt.NDArray[np.bool_]
_UNCHECKED_CORNERS = MoveModel(corner_cutting=True)
"""``model=None``: 8-connected moves, corner cutting not checked."""


@dataclass(frozen=True)
class Violation:
    """One rule broken at one step by one or more robots.

    ``robots`` is sorted ascending. ``cells`` depends on the kind:

    * vertex, obstacle, out_of_bounds: ``(cell,)``;
    * swap: ``(p_a(t), p_a(t+1))`` for the lower-numbered robot ``a`` (the edge, in a's direction);
    * diagonal_crossing: ``(p_a(t), p_a(t+1), p_b(t), p_b(t+1))`` with ``a < b``;
    * corner_cutting, jump: ``(p(t), p(t+1))``.
    """

    kind: ViolationKind
    step: int
    robots: tuple[int, ...]
    cells: tuple[Cell, ...]

    def sort_key(self) -> tuple[int, int, tuple[int, ...], tuple[Cell, ...]]:
        return (self.step, _KIND_INDEX[self.kind], self.robots, self.cells)


@dataclass(frozen=True)
class ValidationReport:
    """All violations of a run, ordered by step, then kind (``VIOLATION_KINDS`` order), robots, cells."""

    violations: tuple[Violation, ...]

    def counts(self) -> dict[str, int]:
        """Violations per kind; every kind is a key (0 when absent) so tables have fixed columns."""
        c = Counter(v.kind for v in self.violations)
        return {k: c.get(k, 0) for k in VIOLATION_KINDS}

    @property
    def ok(self) -> bool:
        """No violation of any kind."""
        return not self.violations

    def collisions(self) -> int:
        """Robot-robot conflicts: vertex + swap + diagonal_crossing."""
        return sum(1 for v in self.violations if v.kind in COLLISION_KINDS)

    def of_kind(self, kind: ViolationKind) -> tuple[Violation, ...]:
        """The violations of one kind, in report order."""
        if kind not in _KIND_INDEX:
            raise ValueError(f"unknown violation kind {kind!r}; expected one of {VIOLATION_KINDS}")
        return tuple(v for v in self.violations if v.kind == kind)


def _as_positions(trajectories: Sequence[Sequence[Cell]]) -> IntArray:
    """Stack trajectories into an ``(N, T + 1, 2)`` int64 array, padding each with its last cell."""
    arrays: list[IntArray] = []
    for i, traj in enumerate(trajectories):
        try:
            raw = np.asarray(traj)
        except ValueError as exc:  # ragged cells, e.g. [(0, 0), (1,)]
            raise ValueError(f"trajectory of robot {i} is ragged: every cell must be an (x, y) pair") from exc
        if raw.size == 0:
            raise ValueError(f"trajectory of robot {i} is empty: it needs at least its start cell")
        if raw.ndim != 2 or raw.shape[1] != 2:
            raise ValueError(
                f"trajectory of robot {i} must be a sequence of (x, y) cells, got array shape {raw.shape}"
            )
        integral = raw.dtype.kind in "iu" or (
            raw.dtype.kind == "f" and bool(np.all(np.isfinite(raw))) and bool(np.all(raw == np.round(raw)))
        )
        if not integral:
            raise ValueError(f"trajectory of robot {i} must hold integer cells, got dtype {raw.dtype}")
        arrays.append(raw.astype(np.int64))
    if not arrays:
        return np.zeros((0, 1, 2), dtype=np.int64)
    length = max(len(a) for a in arrays)
    pos = np.empty((len(arrays), length, 2), dtype=np.int64)
    for i, a in enumerate(arrays):
        pos[i, : len(a)] = a
        pos[i, len(a) :] = a[-1]
    return pos


def _as_mask(obstacles: npt.ArrayLike) -> BoolArray:
    raw = np.asarray(obstacles)
    if raw.ndim != 2 or raw.shape[0] == 0 or raw.shape[1] == 0:
        raise ValueError(f"obstacles must be a non-empty 2-D boolean [y, x] mask, got shape {raw.shape}")
    if raw.dtype != np.bool_ and (raw.dtype.kind not in "iuf" or not bool(np.all((raw == 0) | (raw == 1)))):
        raise ValueError(
            "obstacles must be a boolean [y, x] mask (0/1); pass Grid.obstacles(), not Grid.states"
        )
    return np.asarray(raw, dtype=bool)


def _groups(columns: Sequence[IntArray]) -> Iterator[IntArray]:
    """Index arrays of the groups of two or more rows whose ``columns`` are all equal."""
    n = len(columns[0])
    if n < 2:
        return
    order = np.lexsort(tuple(reversed(columns)))
    differs = np.zeros(n - 1, dtype=bool)
    for col in columns:
        s = col[order]
        differs |= s[1:] != s[:-1]
    starts = np.concatenate(([0], np.flatnonzero(differs) + 1))
    ends = np.concatenate((starts[1:], [n]))
    big = ends - starts >= 2
    for s, e in zip(starts[big].tolist(), ends[big].tolist(), strict=True):
        yield order[s:e]


def _cell(xy: IntArray) -> Cell:
    return (int(xy[0]), int(xy[1]))


def crossing(a_from: Cell, a_to: Cell, b_from: Cell, b_to: Cell) -> bool:
    """Two unit diagonal moves along the two opposite diagonals of one 2x2 square (either direction):
    point robots at the same speed meet in its middle (the ``diagonal_crossing`` rule)."""
    if abs(a_to[0] - a_from[0]) != 1 or abs(a_to[1] - a_from[1]) != 1:
        return False
    if abs(b_to[0] - b_from[0]) != 1 or abs(b_to[1] - b_from[1]) != 1:
        return False
    corner1, corner2 = (b_to[0], b_from[1]), (b_from[0], b_to[1])
    return (a_from == corner1 and a_to == corner2) or (a_from == corner2 and a_to == corner1)


def step_collisions(moves: Sequence[tuple[Cell, Cell]]) -> list[tuple[int, int, CollisionKind]]:
    """The collision rule for one step: every pair ``i < j`` of the moves ``(from, to)`` (robot ``i``
    goes from ``moves[i][0]`` to ``moves[i][1]``; a wait has ``from == to``) that collide, sorted by
    ``(i, j, kind)`` in ``COLLISION_KINDS`` order: ``vertex`` (the same target cell), ``swap`` (they
    exchange cells) or ``diagonal_crossing`` (``crossing``).

    The same rules as ``validate`` applies at that step (tests/test_step_collisions.py checks it); bounds
    and obstacles are not its business (``validate`` leaves out-of-bounds cells out of every check).
    Linear in the number of moves plus the pairs found.
    """
    found: list[tuple[int, int, CollisionKind]] = []
    by_target: dict[Cell, list[int]] = {}
    by_edge: dict[tuple[Cell, Cell], list[int]] = {}
    by_square: dict[Cell, list[int]] = {}
    for j, (u, v) in enumerate(moves):
        u, v = (int(u[0]), int(u[1])), (int(v[0]), int(v[1]))
        for i in by_target.get(v, ()):
            found.append((i, j, "vertex"))
        by_target.setdefault(v, []).append(j)
        if u == v:
            continue
        for i in by_edge.get((v, u), ()):
            found.append((i, j, "swap"))
        by_edge.setdefault((u, v), []).append(j)
        if abs(u[0] - v[0]) == 1 and abs(u[1] - v[1]) == 1:
            square = (min(u[0], v[0]), min(u[1], v[1]))
            for i in by_square.get(square, ()):
                a, b = moves[i]
                if crossing((int(a[0]), int(a[1])), (int(b[0]), int(b[1])), u, v):
                    found.append((i, j, "diagonal_crossing"))
            by_square.setdefault(square, []).append(j)
    found.sort(key=lambda f: (f[0], f[1], _KIND_INDEX[f[2]]))
    return found


def validate(
    trajectories: Sequence[Sequence[Cell]],
    obstacles: npt.ArrayLike,
    model: MoveModel | None = None,
) -> ValidationReport:
    """Check a multi-robot run from positions over time alone (see the module docstring for the rules).

    ``trajectories[i]`` is robot ``i``'s cells at times ``0..T_i`` (tuples or an ``(T_i + 1, 2)`` array);
    ``obstacles`` is a boolean ``[y, x]`` mask that also defines the grid bounds. With no robots the report
    is empty. Raises ValueError for an empty trajectory, cells that are not integer ``(x, y)`` pairs, or a
    mask that is not a non-empty 2-D boolean array.
    """
    blocked = _as_mask(obstacles)
    pos = _as_positions(trajectories)
    height, width = blocked.shape
    n_robots, n_times = pos.shape[0], pos.shape[1]
    out: list[Violation] = []
    if n_robots == 0:
        return ValidationReport(())

    xs, ys = pos[:, :, 0], pos[:, :, 1]
    inside: BoolArray = (xs >= 0) & (xs < width) & (ys >= 0) & (ys < height)
    robot_idx = np.broadcast_to(np.arange(n_robots, dtype=np.int64)[:, None], (n_robots, n_times))
    time_idx = np.broadcast_to(np.arange(n_times, dtype=np.int64)[None, :], (n_robots, n_times))

    # --- states at time t -------------------------------------------------------------------------------
    for r, t in zip(*np.nonzero(~inside), strict=True):
        out.append(Violation("out_of_bounds", int(t), (int(r),), (_cell(pos[r, t]),)))

    on_obstacle = np.zeros_like(inside)
    on_obstacle[inside] = blocked[ys[inside], xs[inside]]
    for r, t in zip(*np.nonzero(on_obstacle), strict=True):
        out.append(Violation("obstacle", int(t), (int(r),), (_cell(pos[r, t]),)))

    vt, vx, vy, vr = time_idx[inside], xs[inside], ys[inside], robot_idx[inside]
    for g in _groups((vt, vx, vy)):
        robots = tuple(sorted(int(r) for r in vr[g]))
        out.append(Violation("vertex", int(vt[g[0]]), robots, ((int(vx[g[0]]), int(vy[g[0]])),)))

    if n_times >= 2:
        out.extend(_move_violations(pos, inside, blocked, model))

    out.sort(key=Violation.sort_key)
    return ValidationReport(tuple(out))


def _move_violations(
    pos: IntArray, inside: BoolArray, blocked: BoolArray, model: MoveModel | None
) -> list[Violation]:
    """The move kinds (jump, corner_cutting, swap, diagonal_crossing) of the moves from t to t + 1,
    reported at step t + 1."""
    out: list[Violation] = []
    n_robots, n_times = pos.shape[0], pos.shape[1]
    width = blocked.shape[1]
    robot_idx = np.broadcast_to(np.arange(n_robots, dtype=np.int64)[:, None], (n_robots, n_times))
    time_idx = np.broadcast_to(np.arange(n_times, dtype=np.int64)[None, :], (n_robots, n_times))
    src, dst = pos[:, :-1], pos[:, 1:]
    both_inside = inside[:, :-1] & inside[:, 1:]
    dx, dy = dst[:, :, 0] - src[:, :, 0], dst[:, :, 1] - src[:, :, 1]
    adx, ady = np.abs(dx), np.abs(dy)
    diagonal = both_inside & (adx == 1) & (ady == 1)
    step_idx = time_idx[:, 1:]
    move_robot = robot_idx[:, :-1]

    rule = model if model is not None else _UNCHECKED_CORNERS
    jump = both_inside & ~rule.is_step(dx, dy)
    for r, t in zip(*np.nonzero(jump), strict=True):
        out.append(Violation("jump", int(t) + 1, (int(r),), (_cell(src[r, t]), _cell(dst[r, t]))))

    if rule.checks_corners:
        rr, tt = np.nonzero(diagonal)
        cut = rule.cuts_corner(blocked, src[rr, tt], dst[rr, tt])
        for r, t in zip(rr[cut].tolist(), tt[cut].tolist(), strict=True):
            out.append(Violation("corner_cutting", t + 1, (r,), (_cell(src[r, t]), _cell(dst[r, t]))))

    # Swaps: group moves by (step, undirected edge); a group holding both directions is a swap.
    moving = both_inside & ((dx != 0) | (dy != 0))
    src_id = src[:, :, 1] * width + src[:, :, 0]
    dst_id = dst[:, :, 1] * width + dst[:, :, 0]
    m_step, m_robot = step_idx[moving], move_robot[moving]
    m_src, m_dst = src_id[moving], dst_id[moving]
    lo, hi, forward = np.minimum(m_src, m_dst), np.maximum(m_src, m_dst), m_src < m_dst
    for g in _groups((m_step, lo, hi)):
        fwd, rev = m_robot[g][forward[g]].tolist(), m_robot[g][~forward[g]].tolist()
        for a0 in fwd:
            for b0 in rev:
                a, b = min(a0, b0), max(a0, b0)
                t = int(m_step[g[0]]) - 1
                out.append(Violation("swap", t + 1, (a, b), (_cell(pos[a, t]), _cell(pos[a, t + 1]))))

    # Diagonal crossings: group unit diagonal moves by (step, 2x2 square); opposite diagonals cross.
    d_step, d_robot = step_idx[diagonal], move_robot[diagonal]
    sq_x = np.minimum(src[:, :, 0], dst[:, :, 0])[diagonal]
    sq_y = np.minimum(src[:, :, 1], dst[:, :, 1])[diagonal]
    main_diag = (dx == dy)[diagonal]
    for g in _groups((d_step, sq_x, sq_y)):
        one, other = d_robot[g][main_diag[g]].tolist(), d_robot[g][~main_diag[g]].tolist()
        for a0 in one:
            for b0 in other:
                a, b = min(a0, b0), max(a0, b0)
                t = int(d_step[g[0]]) - 1
                cells = (_cell(pos[a, t]), _cell(pos[a, t + 1]), _cell(pos[b, t]), _cell(pos[b, t + 1]))
                out.append(Violation("diagonal_crossing", t + 1, (a, b), cells))
    return out
