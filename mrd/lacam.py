"""A complete joint planner for a group of robots: LaCAM (Okumura, AAAI 2023) over PIBT (Okumura et al.,
AIJ 2022), under exactly the move rules of ``mrd.validate``.

The escape layer of ``mrdstar`` (``mrd.escape``) calls it when MR-D* Lite's priority rules leave robots
stuck; it is plain and self-contained so that it can be tested on its own and later compiled.

* A *configuration* (``Config``) is one cell id per robot of the group, ``id = y * width + x``.
* A joint move from ``Q`` to ``Q'`` is legal when every robot stays or moves to a neighbour under the move
  model (corner cutting around static obstacles forbidden unless ``corner_cutting``), and no two robots
  share a cell (vertex), exchange cells (swap) or move along the two diagonals of one 2x2 square
  (diagonal crossing). Moving into a cell that another robot leaves in the same step is legal, as in the
  validator.
* PIBT builds one successor configuration greedily (priority inheritance with backtracking, using each
  robot's distance table); LaCAM searches the configuration graph depth-first, and each configuration's
  *constraint tree* eventually enumerates every successor, so the search is complete: given enough
  budget it finds a plan whenever one exists.

* PIBT has LaCAM2's *swap* operation (Okumura, LaCAM3's ``swap_possible_and_required``): a robot whose
  best move is into a robot it must pass in a corridor with no room to let it by backs out instead
  (its candidates reversed) and pulls that robot into the cell it leaves; without it, PIBT cannot pass
  two robots in a 1-wide door and LaCAM must enumerate constraints for it.

Tie-breaks (deterministic, no random state): candidate cells by (distance to goal, a cell that is not
another robot's goal before one that is, staying before moving, direction order N, NE, E, SE, S, SW, W,
NW); robots by PIBT's dynamic priority (higher first, see ``_node``), then index. The second key keeps a
robot pushed off its goal from stepping into the dead end that is another robot's goal (room-32-32-4
with 200 agents: the all-robot LaCAM failed within 400,000 iterations from where MR-D* Lite had stalled,
two such pairs oscillating; with it, 180 iterations).
"""

from __future__ import annotations

import functools
import itertools
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

from mrd import joint_bfs, joint_moves
from mrd.moves import MoveModel

Config = tuple[int, ...]
"""One cell id per robot of the group (LaCAM's configuration)."""

UNREACHABLE = 1 << 40


FailKind = Literal["budget", "exhausted", "unreachable"]


class JointPlanFailed(Exception):
    """No plan found: ``kind`` says why: ``budget`` (the iterations ran out), ``exhausted`` (the search
    space is exhausted: no plan exists with the outsiders where they stand) or ``unreachable`` (a robot
    cannot reach its goal even alone)."""

    def __init__(self, message: str, kind: FailKind = "budget", iterations: int = 0) -> None:
        super().__init__(message)
        self.kind: FailKind = kind
        self.iterations = iterations


@dataclass(frozen=True, eq=False)
class JointGraph:
    """The cells a group may use and their legal neighbours (static obstacles and outsiders removed), as
    CSR arrays: cell ``s``'s neighbours are ``idx[ptr[s]:ptr[s + 1]]``, in direction order.

    ``build`` makes it with numpy from the move model's table (``mrd.joint_moves``); one graph is kept per
    map state (walls and outsiders), with its lazy distance tables (``table``), for the next escape that
    meets the same state."""

    width: int
    height: int
    ptr: npt.NDArray[np.int64]
    idx: npt.NDArray[np.int64]
    open_mask: npt.NDArray[np.bool_]
    """Per cell id: may the group stand there."""

    @classmethod
    def build(
        cls, walls: npt.NDArray[np.bool_], occupied: npt.NDArray[np.bool_], model: MoveModel
    ) -> JointGraph:
        """``walls``: static obstacles ``[y, x]`` (they also forbid cutting corners); ``occupied``: cells
        the group may not enter at all (robots outside the group), which do not count as corners. The same
        state (walls, occupied, model) gives the same graph object (``joint_moves.GRAPHS``)."""
        h, w = walls.shape
        key = joint_moves.state_key(walls, occupied, model)
        graph = joint_moves.GRAPHS.get(key)
        if isinstance(graph, JointGraph):
            return graph
        ptr, idx, open_mask = joint_moves.wall_moves(walls, model).restrict(occupied)
        graph = cls(w, h, ptr, idx, open_mask)
        joint_moves.GRAPHS.put(key, graph)
        return graph

    @functools.cached_property
    def neighbours(self) -> Mapping[int, tuple[int, ...]]:
        """Per cell id: neighbour ids in direction order (empty for a blocked cell), made when asked."""
        return joint_moves.Neighbours(self.ptr, self.idx)

    @functools.cached_property
    def open_cells(self) -> tuple[bool, ...]:
        """Per cell id: may the group stand there."""
        return tuple(self.open_mask.tolist())

    @functools.cached_property
    def cell_xy(self) -> tuple[list[int], list[int]]:
        """Per cell id: its x and its y."""
        ys, xs = np.divmod(np.arange(self.width * self.height, dtype=np.int64), self.width)
        return xs.tolist(), ys.tolist()

    @functools.cached_property
    def _tables(self) -> dict[int, joint_bfs.DistTable]:
        return {}

    def nbytes(self) -> int:
        """Bytes of its arrays and distance tables (what the graph cache weighs)."""
        cells = self.width * self.height
        return int(self.ptr.nbytes + self.idx.nbytes + cells + len(self._tables) * cells * 8)

    def table(self, goal: int) -> joint_bfs.DistTable:
        """Moves to ``goal`` (``UNREACHABLE`` where there is no way): lazy (``mrd.joint_bfs.DistTable``),
        one per goal, kept with the graph, so every search on this map state shares what was computed."""
        t = self._tables.get(goal)
        if t is None:
            t = joint_bfs.DistTable(goal, self.ptr, self.idx, UNREACHABLE, bool(self.open_mask[goal]))
            self._tables[goal] = t
        return t

    def distances(self, goal: int) -> list[int]:
        """Moves to ``goal`` from every cell (breadth-first; ``UNREACHABLE`` where there is no way): the
        eager table, the reference of ``table``.

        Moves are symmetric, so a search from the goal gives the distance to it (``mrd.joint_bfs``:
        compiled when the kernel is available, ``distances_reference`` otherwise)."""
        if not self.open_mask[goal]:
            return [UNREACHABLE] * (self.width * self.height)
        return joint_bfs.distances(goal, self.neighbours_list(), UNREACHABLE, self._csr)

    def _csr(self) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        return self.ptr, self.idx

    def neighbours_list(self) -> tuple[tuple[int, ...], ...]:
        """Every cell's neighbours, as tuples (``neighbours`` in full)."""
        flat = self.idx.tolist()
        ends = self.ptr.tolist()
        return tuple(tuple(flat[a:b]) for a, b in itertools.pairwise(ends))

    def distances_reference(self, goal: int) -> list[int]:
        """``distances`` in plain Python (the oracle of the compiled one)."""
        if not self.open_mask[goal]:
            return [UNREACHABLE] * (self.width * self.height)
        return joint_bfs.distances_reference(goal, self.neighbours_list(), UNREACHABLE)


@dataclass
class _Constraint:
    """A node of LaCAM's low-level search: robot ``who`` must go to ``where`` (plus the parent's)."""

    parent: _Constraint | None
    who: int
    where: int
    depth: int

    def assignments(self) -> list[tuple[int, int]]:
        out = []
        c: _Constraint | None = self
        while c is not None and c.depth > 0:
            out.append((c.who, c.where))
            c = c.parent
        return out


@dataclass
class _Node:
    config: Config
    parent: _Node | None
    priorities: tuple[float, ...]
    order: tuple[int, ...]
    g: int = 0
    """Steps from the start along the shortest known way (LaCAM*'s rewiring keeps it up to date)."""
    h: int = 0
    """The longest solo distance to go: a lower bound on the steps left."""
    tree: deque[_Constraint] = field(default_factory=deque)
    neighbours: list[_Node] = field(default_factory=list)


class JointPlanner:
    """Plans a group from ``starts`` to ``goals`` on a ``JointGraph``; see the module docstring."""

    def __init__(self, graph: JointGraph, starts: Sequence[int], goals: Sequence[int]) -> None:
        if len(starts) != len(goals):
            raise ValueError("starts and goals differ in length")
        self.graph = graph
        self.starts: Config = tuple(starts)
        self.goals: Config = tuple(goals)
        self.n = len(starts)
        self.dist = [graph.table(g) for g in self.goals]
        """Per robot: its lazy distance table (``JointGraph.table``), shared with other searches."""
        self.nil = -1
        size = graph.width * graph.height
        self._now = [self.nil] * size  # robot at a cell in the configuration being expanded
        self._next = [self.nil] * size  # robot that reserved a cell for the next configuration
        self._x, self._y = graph.cell_xy
        self._cands: dict[tuple[int, int], list[int]] = {}
        self.iterations = 0
        """Iterations used by the last ``plan``."""
        self._goal_cells = frozenset(self.goals)
        """The robots' goal cells (the candidates' second key, ``_candidates``)."""

    def _candidates(self, i: int, u: int) -> list[int]:
        """Robot i's moves from u, best first: fixed for the whole search, so computed once."""
        key = (i, u)
        cands = self._cands.get(key)
        if cands is None:
            di = self.dist[i]
            mine = self.goals[i]
            goals = self._goal_cells
            # sorted() is stable: among equal distances, cells that are no other robot's goal, then
            # staying (first) and direction order
            cands = sorted([u, *self.graph.neighbours[u]], key=lambda v: (di[v], v != mine and v in goals))
            self._cands[key] = cands
        return cands

    def _node(self, q: Config, parent: _Node | None) -> _Node:
        """PIBT's dynamic priorities (as in LaCAM2): +1 for every step a robot is away from its goal,
        back to its fraction at the goal; the start's fractions order robots by distance to goal."""
        if parent is None:
            size = self.graph.width * self.graph.height + 1
            prio = tuple([self.dist[i][q[i]] / size for i in range(self.n)])
        else:
            goals = self.goals
            prio = tuple([
                p + 1.0 if q[i] != goals[i] else p - int(p) for i, p in enumerate(parent.priorities)
            ])  # fmt: skip
        # highest priority first, ties by index: sorted() is stable, also with reverse=True
        order = tuple(sorted(range(self.n), key=prio.__getitem__, reverse=True))
        h = max([d[c] for d, c in zip(self.dist, q, strict=True)], default=0)
        node = _Node(q, parent, prio, order, 0 if parent is None else parent.g + 1, h)
        node.tree.append(_Constraint(None, -1, -1, 0))
        return node

    def plan(self, max_iterations: int = 100_000, refine_iterations: int = 0) -> list[Config]:
        """Configurations from the starts to the goals (both included).

        Every configuration met again is linked to the one it was met from and the shorter way is kept
        (LaCAM*'s rewiring, which does not change the search, only the plan read back). After the first
        plan, up to ``refine_iterations`` more iterations continue the search (LaCAM*: configurations
        whose steps so far plus solo distance to go cannot beat the plan are dropped), which can only
        shorten it. ``self.iterations`` counts the iterations used.

        Raises ``JointPlanFailed`` when the search space is exhausted (no plan) or after
        ``max_iterations`` low-level expansions."""
        self.iterations = 0
        for i in range(self.n):
            if self.dist[i][self.starts[i]] >= UNREACHABLE:
                raise JointPlanFailed(f"robot {i} of the group cannot reach its goal", "unreachable")
        root = self._node(self.starts, None)
        explored: dict[Config, _Node] = {self.starts: root}
        stack = [root]
        goal: _Node | None = None
        limit = max_iterations
        while self.iterations < limit:
            self.iterations += 1
            if not stack:
                if goal is not None:
                    break
                raise JointPlanFailed("no joint plan exists", "exhausted", self.iterations)
            node = stack[-1]
            if goal is not None and node.g + node.h >= goal.g:
                stack.pop()  # cannot lead to a shorter plan
                continue
            if node.config == self.goals and goal is None:
                goal = node
                if refine_iterations <= 0:
                    break
                limit = self.iterations + refine_iterations
                continue
            if not node.tree:
                stack.pop()
                continue
            c = node.tree.popleft()
            if c.depth < self.n:
                i = node.order[c.depth]
                for v in self._candidates(i, node.config[i]):
                    node.tree.append(_Constraint(c, i, v, c.depth + 1))
            q_new = self._successor(node, c)
            if q_new is None:
                continue
            known = explored.get(q_new)
            if known is not None:
                if known is not node:
                    node.neighbours.append(known)
                    known.neighbours.append(node)
                    self._rewire(node, known)
                    if goal is not None:
                        stack.append(known)  # LaCAM*: search on from it
                continue
            child = self._node(q_new, node)
            node.neighbours.append(child)
            child.neighbours.append(node)
            explored[q_new] = child
            stack.append(child)
        if goal is None:
            raise JointPlanFailed(
                f"no joint plan within {max_iterations} iterations", "budget", self.iterations
            )
        return self._backtrack(goal)

    @staticmethod
    def _rewire(a: _Node, b: _Node) -> None:
        """Shorter ways through the new link a - b, passed on (unit steps, so first come is shortest)."""
        if a.g > b.g:
            a, b = b, a
        if a.g + 1 >= b.g:
            return
        b.g, b.parent = a.g + 1, a
        queue = deque([b])
        while queue:
            u = queue.popleft()
            for v in u.neighbours:
                if u.g + 1 < v.g:
                    v.g, v.parent = u.g + 1, u
                    queue.append(v)

    @staticmethod
    def _backtrack(node: _Node) -> list[Config]:
        out = []
        n: _Node | None = node
        while n is not None:
            out.append(n.config)
            n = n.parent
        return out[::-1]

    # ---- PIBT's swap (Okumura, LaCAM2 / LaCAM3: ``swap_possible_and_required``) -------------------
    def _swap_mate(self, i: int, u: int, cands: list[int]) -> int:
        """The robot i should swap with by backing out and pulling it (nil if none): i's best move is
        into a robot whose way to pass is a corridor too narrow to let them by each other."""
        best = cands[0]
        if best == u:
            return self.nil
        now = self._now
        j = now[best]
        if j != self.nil and j != i and self._swap_required(i, j, u, best) and self._swap_possible(best, u):
            return j
        for w in self.graph.neighbours[u]:
            k = now[w]
            if k == self.nil or k == i or w == best:
                continue
            if self._swap_required(k, i, u, best) and self._swap_possible(best, u):
                return k
        return self.nil

    def _pull_options(self, puller: int, pusher: int) -> tuple[int, int]:
        """(cells the robot at ``puller`` could be pulled to, other than ``pusher`` and dead ends held by
        a robot at its goal; the last such cell)."""
        n, last = 0, self.nil
        nbrs, now, goals = self.graph.neighbours, self._now, self.goals
        for w in nbrs[puller]:
            a = now[w]
            if w == pusher or (len(nbrs[w]) == 1 and a != self.nil and goals[a] == w):
                continue
            n += 1
            last = w
        return n, last

    def _swap_required(self, pusher: int, puller: int, v_pusher: int, v_puller: int) -> bool:
        """Must the two swap: along the corridor ahead, is there no place to let the pusher by?"""
        d_push, d_pull = self.dist[pusher], self.dist[puller]
        for _ in range(self.graph.width * self.graph.height):
            if not d_push[v_puller] < d_push[v_pusher]:
                break
            n, nxt = self._pull_options(v_puller, v_pusher)
            if n >= 2:
                return False  # room to pass
            if n <= 0:
                break
            v_pusher, v_puller = v_puller, nxt
        return d_pull[v_pusher] < d_pull[v_puller] and (
            d_push[v_pusher] == 0 or d_push[v_puller] < d_push[v_pusher]
        )

    def _swap_possible(self, v_pusher: int, v_puller: int) -> bool:
        """Is there a cell to back into, somewhere behind, where the two can pass?"""
        origin = v_pusher
        for _ in range(self.graph.width * self.graph.height):
            if v_puller == origin:
                return False
            n, nxt = self._pull_options(v_puller, v_pusher)
            if n >= 2:
                return True
            if n <= 0:
                return False
            v_pusher, v_puller = v_puller, nxt
        return False

    # ---- successor generation (PIBT under constraints) -----------------------------------------
    def _successor(self, node: _Node, c: _Constraint) -> Config | None:
        q_from = node.config
        q_to = [self.nil] * self.n
        now, nxt = self._now, self._next
        for i, u in enumerate(q_from):
            now[u] = i
        try:
            for who, where in c.assignments():
                if not self._legal(who, q_from[who], where, q_from, q_to):
                    return None
                q_to[who] = where
                nxt[where] = who
            for i in node.order:
                if q_to[i] == self.nil and not self._pibt(i, q_from, q_to):
                    return None
            return tuple(q_to)
        finally:
            for u in q_from:
                now[u] = self.nil
            for v in q_to:
                if v != self.nil:
                    nxt[v] = self.nil

    def _legal(self, i: int, u: int, v: int, q_from: Config, q_to: list[int]) -> bool:
        """Robot i moving u -> v against the moves decided so far: no vertex, swap or crossing."""
        if self._next[v] != self.nil:
            return False
        j = self._now[v]
        if j != self.nil and j != i and q_to[j] == u:
            return False  # swap
        xu, yu, xv, yv = self._x[u], self._y[u], self._x[v], self._y[v]
        if xu != xv and yu != yv:  # a diagonal: the other diagonal of the square is a <-> b
            w = self.graph.width
            a, b = yu * w + xv, yv * w + xu
            ka, kb = self._now[a], self._now[b]
            if (ka != self.nil and q_to[ka] == b) or (kb != self.nil and q_to[kb] == a):
                return False
        return True

    def _pibt(self, i: int, q_from: Config, q_to: list[int]) -> bool:
        u = q_from[i]
        cands = self._cands.get((i, u)) or self._candidates(i, u)  # never empty: staying is one
        if cands[0] == u and self._next[u] == self.nil:
            # the loop below, shortened: staying is legal (u is free for the next step and i's own; no
            # swap or diagonal), no robot is to push, and there is no mate when the best move is to stay
            q_to[i] = u
            self._next[u] = i
            return True
        mate = self._swap_mate(i, u, cands)
        if mate != self.nil:
            cands = cands[::-1]  # back out first, pulling the mate after (LaCAM2's swap)
        for k, v in enumerate(cands):
            if not self._legal(i, u, v, q_from, q_to):
                continue
            q_to[i] = v
            self._next[v] = i
            j = self._now[v]
            if j != self.nil and j != i and q_to[j] == self.nil and not self._pibt(j, q_from, q_to):
                # j found no way out of v, so it stays there: v is j's, try i's next candidate
                self._next[v] = j
                q_to[i] = self.nil
                continue
            if (
                k == 0 and mate != self.nil and q_to[mate] == self.nil
                and self._legal(mate, q_from[mate], u, q_from, q_to)
            ):  # fmt: skip
                q_to[mate] = u  # the mate follows into the cell i leaves
                self._next[u] = mate
            return True
        # not even staying is possible (u was taken by the robot that pushed i, or by a constraint)
        q_to[i] = u
        return False
