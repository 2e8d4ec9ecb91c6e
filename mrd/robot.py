"""One robot's own state in a multi-robot run: position, heading, belief map, D* Lite search and the
cells temporarily blocked for it (AUVs). Planners own a list of these; nothing here is shared.

A robot's D* Lite sees a cell as blocked when its belief says OBSTACLE or the cell is a temporary block.
Unknown cells are planned through (freespace assumption) until the robot's sensors see them.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from mrd.dstar_fast import make_dstar
from mrd.dstar_lite import DStarLite
from mrd.events import AuvCell, DStarKeys
from mrd.grid import FREE, OBSTACLE, UNKNOWN, Cell
from mrd.moves import Heading, SmallestTurn, TieBreak, direction_of, snap_heading
from mrd.planner import ACTIVE, AT_GOAL, RobotStatus
from mrd.scenario import TRUTH_HIDDEN, RobotSpec, Scenario

_OBSTACLE = int(OBSTACLE)
"""``CellState.OBSTACLE`` as a plain int, for the per-cell lookups of the step loop."""


class StartKnowledge:
    """What every robot of a scenario knows at the start (``Scenario.initial_belief``), its blocked mask
    and its count of unknown cells: computed once per planner, each robot copies the belief."""

    def __init__(self, scenario: Scenario) -> None:
        self.belief: npt.NDArray[np.uint8] = scenario.initial_belief().states
        self.blocked: npt.NDArray[np.bool_] = self.belief == OBSTACLE
        self.unknown = int(np.count_nonzero(self.belief == UNKNOWN))


class RobotAgent:
    def __init__(
        self, index: int, spec: RobotSpec, scenario: Scenario, tie_break: TieBreak | None = None,
        start: StartKnowledge | None = None,
    ) -> None:  # fmt: skip
        start = start or StartKnowledge(scenario)
        self.index = index
        self.id = spec.id
        self.start = spec.start
        self.goal = spec.goal
        self.pos: Cell = spec.start
        self.heading: Heading = snap_heading(spec.goal[0] - spec.start[0], spec.goal[1] - spec.start[1])
        self.belief: npt.NDArray[np.uint8] = start.belief.copy()
        self.dstar: DStarLite = make_dstar(
            start.blocked, spec.start, spec.goal, scenario.model, tie_break or SmallestTurn()
        )
        self.dstar.compute_shortest_path()  # lines 58-59 of Fig. 40: the initial plan, before any sensing
        self.temp: dict[Cell, AuvCell] = {}
        self.temp_changes = 0
        """Counts the changes of ``temp`` (part of a parked robot's record key, ``finish_step``)."""
        self.status: RobotStatus = AT_GOAL if spec.start == spec.goal else ACTIVE
        self.keep_plans = False
        """Set by the MR-D* Lite planners: ``keep`` is tracked (docs/decisions.md, plans kept among ties)."""
        self.keep: Cell | None = None
        """The next cell of the plan the robot followed last step: among equally good successors it
        wins (the paper's "the paths of robots remain unchanged", section 3.4)."""
        self._memo_key: tuple[object, ...] | None = None
        self._memo: tuple[Cell, Heading] | None = None
        self.forced: Cell | None = None
        """Set by ``MRDStarLite`` from its escape layer's decision (or its guard's hold): the next cell is
        decided for this robot (its own D* Lite plan and AUVs are not used this step)."""
        self._w, self._h = scenario.width, scenario.height
        self._unknown = start.unknown
        """Cells of the belief still unknown: none (a fully known map) makes sensing free."""
        self._sensed_at: tuple[Cell, int] | None = None
        """Where and with what radius the robot last sensed: its window holds no unknown cell since."""

    # ---- sensing -------------------------------------------------------------------------------
    def sense(self, truth: npt.NDArray[np.uint8], radius: int) -> tuple[Cell, ...]:
        """Look at the (2r+1)^2 window: unknown cells become known; returns new obstacles, row-major.

        Nothing to see (no unknown cell left, or the window sensed last) returns at once."""
        if self._unknown == 0 or self._sensed_at == (self.pos, radius):
            return ()
        self._sensed_at = (self.pos, radius)
        x, y = self.pos
        y0, y1 = max(0, y - radius), min(self._h, y + radius + 1)
        x0, x1 = max(0, x - radius), min(self._w, x + radius + 1)
        window = self.belief[y0:y1, x0:x1]
        unknown = window == UNKNOWN
        if not unknown.any():
            return ()
        self._unknown -= int(np.count_nonzero(unknown))
        hidden = truth[y0:y1, x0:x1] == TRUTH_HIDDEN
        found = unknown & hidden
        window[unknown & ~hidden] = FREE
        window[found] = OBSTACLE
        cells = tuple((int(cx) + x0, int(cy) + y0) for cy, cx in zip(*np.nonzero(found), strict=True))
        for c in cells:
            self.dstar.set_blocked(c, True)
        return cells

    # ---- temporary blocks (AUVs) ---------------------------------------------------------------
    def clear_temp(self) -> None:
        """Line 30 of Fig. 40: all AUVs set for this robot before are cleared."""
        if not self.temp:
            return
        belief, set_blocked = self.belief, self.dstar.set_blocked
        for x, y in self.temp:
            set_blocked((x, y), belief.item(y, x) == _OBSTACLE)
        self.temp.clear()
        self.temp_changes += 1

    def add_temp(self, cells: tuple[Cell, ...], template: str, source: int) -> tuple[Cell, ...]:
        """Block cells for this robot; its own cell and off-map cells are skipped. Returns those added."""
        added = []
        for c in cells:
            if c == self.pos or not (0 <= c[0] < self._w and 0 <= c[1] < self._h):
                continue
            if c not in self.temp:
                self.temp[c] = AuvCell(c, template, source)
                self.temp_changes += 1
                self.dstar.set_blocked(c, True)
            added.append(c)
        return tuple(added)

    # ---- plan ----------------------------------------------------------------------------------
    def next_move(self) -> tuple[Cell, Heading] | None:
        """Where the current plan goes next (ties: smallest turn, then right); None when not moving.

        Memoized until the robot's search, cell, heading or status changes: the pair checks of MR-D*
        Lite ask for it hundreds of times per step."""
        key = (self.dstar.version, self.pos, self.heading, self.keep, self.status, self.forced)
        if key != self._memo_key:
            self._memo = self._next_move()
            self._memo_key = key
        return self._memo

    def _next_move(self) -> tuple[Cell, Heading] | None:
        if self.forced is not None:
            if self.forced == self.pos:
                return None
            return self.forced, direction_of(self.forced[0] - self.pos[0], self.forced[1] - self.pos[1])
        if self.status != ACTIVE:
            return None
        nxt = self.dstar.next_move(self.heading)
        keep = self.keep
        if nxt is None or keep is None or nxt[0] == keep:
            return nxt
        succ = self.dstar.best_successors()
        best = min(v for _d, _c, v in succ)
        for d, c, v in succ:
            if c == keep and v == best:
                return keep, d
        return nxt

    def next_cell(self) -> Cell:
        """p_{c+1}: the next cell of the current plan, or the current cell when the robot will not move."""
        nxt = self.next_move()
        return self.pos if nxt is None else nxt[0]

    def moving_heading(self, next_cell: Cell) -> Heading:
        """The direction the robot is going: towards ``next_cell``, or its last heading if staying."""
        if next_cell == self.pos:
            return self.heading
        return direction_of(next_cell[0] - self.pos[0], next_cell[1] - self.pos[1])

    def keys(self, expansions: int) -> DStarKeys:
        d = self.dstar
        return DStarKeys(
            km=d.km,
            start_key=d.start_key(),
            top_key=d.top_key(),
            queue_size=d.queue_size,
            expansions=expansions,
            g_start=d.g(self.pos),
            rhs_start=d.rhs(self.pos),
        )

    # ---- move ----------------------------------------------------------------------------------
    def advance(self, cell: Cell) -> None:
        keeps = self.keep_plans and self.status == ACTIVE and self.forced is None
        plan = self.dstar.path(self.heading, 3) if keeps else []
        self.keep = plan[2] if len(plan) == 3 and plan[1] == cell else None
        if cell != self.pos:
            self.heading = direction_of(cell[0] - self.pos[0], cell[1] - self.pos[1])
            self.pos = cell
            self.dstar.move_start(cell)
        if self.pos == self.goal and self.status == ACTIVE:
            self.status = AT_GOAL
