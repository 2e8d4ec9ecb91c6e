"""Column names of every analysis table and metric, defined once.

Code refers to these constants (never to string literals) and ``docs/analysis.md`` embeds the table that
``metrics_markdown()`` renders from ``METRICS``; a test keeps the two in sync, so a renamed or redefined
metric cannot drift away from its documentation.
"""

from __future__ import annotations

from dataclasses import dataclass

from mrd.events import CONFLICT_KINDS
from mrd.validate import VIOLATION_KINDS

# ---- keys shared by the loaded tables -----------------------------------------------------------------
RUN = "run"
"""Run key: the file's stem, or its path when two loaded files share a stem."""
FILE = "file"
STEP = "step"
ROBOT = "robot"
"""Robot index in priority order (0 = highest priority = R1 in the paper)."""
ROBOT_ID = "robot_id"
X = "x"
Y = "y"
ACTION = "action"
START_X, START_Y, GOAL_X, GOAL_Y = "start_x", "start_y", "goal_x", "goal_y"

# runs table
SCENARIO = "scenario"
FAMILY = "family"
PLANNER = "planner"
SEED = "seed"
WIDTH = "width"
HEIGHT = "height"
ROBOTS = "robots"
VERSION = "version"
SCHEMA_VERSION = "schema_version"
COST = "cost"
CORNER_CUTTING = "corner_cutting"
CONNECTIVITY = "connectivity"
SENSING_RADIUS = "sensing_radius"
MAX_STEPS = "max_steps"
STATUS = "status"
DESCRIPTION = "description"

# conflicts table
HIGHER = "higher"
LOWER = "lower"
TYPE = "type"
TEMPLATE = "template"
N_CELLS = "n_cells"
"""A conflict's cells newly made AUVs for its target (NA in recordings made before it was stored)."""
N_CELLS_TOTAL = "n_cells_total"
"""All cells the conflict's rule names for its target, also those that already were AUVs."""
TARGET = "target"

# escapes table (mrdstar's escape layer; its action column is ACTION)
TRIGGER = "trigger"
CAUSE = "cause"
CHAIN = "chain"
GROUP_SIZE = "group_size"
PLAN_STEPS = "plan_steps"
LOWER_BOUND = "lower_bound"
"""An escape plan's lower bound (``EscapeEvent.lower_bound``; NA in recordings made before it was stored)."""
PLAN_METHOD = "method"
"""How an escape plan was made: ``lacam``, ``sequential`` (``EscapeEvent.method``; "" before)."""
ESCAPE_START = "start"

# planner table
KM, K1, K2, TOP_K1, TOP_K2 = "km", "k1", "k2", "top_k1", "top_k2"
QUEUE_SIZE = "queue_size"
EXPANSIONS = "expansions"
G, RHS = "g", "rhs"
REPLAN_US = "replan_us"

# deadlocks table
KIND = "kind"
PERIOD = "period"
DURATION = "duration"
CELL_X, CELL_Y = "cell_x", "cell_y"
VISITS = "visits"
RESOLVED = "resolved"
"""Every robot of the episode is at its goal at the end of the run (it was a wait, not a deadlock)."""
STALL, LIVELOCK, REVISIT = "stall", "livelock", "revisit"
DEADLOCK_KINDS: tuple[str, ...] = (STALL, LIVELOCK, REVISIT)

# detector defaults (docs/analysis.md), used as ``mrd.analysis.deadlocks.DEFAULT_*``; kept here because
# this module imports no pandas, so ``mrd analyze --help`` can show them cheaply
DEFAULT_K = 10
"""stall: moves without progress."""
DEFAULT_MAX_PERIOD = 16
"""livelock: longest cycle looked for. 16 covers a robot circling a 2x3 block of cells (perimeter 10) or
an 8-neighbour ring twice over; longer periods look more like wandering than like a livelock, and the
detector's work grows with the period."""
DEFAULT_MIN_REPEATS = 2
"""livelock: times the first configuration of a window recurs."""
DEFAULT_MIN_VISITS = 3
"""revisit: separate visits of one cell."""

# collisions table (one row per validator violation)
ROBOTS_INVOLVED = "robots_involved"
CELLS = "cells"

# ---- per-robot metrics ---------------------------------------------------------------------------------
REACHED = "reached"
ARRIVAL_STEP = "arrival_step"
MOVES = "moves"
WAITS = "waits"
LENGTH = "length"
STRAIGHT_LINE = "straight_line"
DEVIATION = "deviation"
SOLO_LENGTH = "solo_length"
DEVIATION_VS_SOLO = "deviation_vs_solo"
REPLANS = "replans"
CONFLICTS = "conflicts"


def conflict_col(kind: str) -> str:
    """``conflicts_CST1`` ...: conflicts of one type (per robot: involving it; per run: all)."""
    return f"conflicts_{kind}"


CONFLICT_COLS: tuple[str, ...] = tuple(conflict_col(k) for k in CONFLICT_KINDS)

# ---- per-run metrics -----------------------------------------------------------------------------------
SUCCESS = "success"
REACHED_ALL = "reached_all"
MAKESPAN = "makespan"
SUM_OF_COSTS = "sum_of_costs"
SUM_OF_LENGTHS = "sum_of_lengths"
STEPS_TAKEN = "steps"
COLLISIONS = "collisions"


def collision_col(kind: str) -> str:
    """``collisions_vertex`` ...: validator violations of one kind in a run."""
    return f"collisions_{kind}"


COLLISION_COLS: tuple[str, ...] = tuple(collision_col(k) for k in VIOLATION_KINDS)
STALLS, LIVELOCKS, REVISITS = "stalls", "livelocks", "revisits"
ESCAPES = "escapes"
UNRESOLVED = "unresolved_deadlocks"
ISR = "isr"
CSR = "csr"
SOC_LB = "soc_lb"
MAKESPAN_LB = "makespan_lb"
SOC_RATIO = "soc_ratio"
MAKESPAN_RATIO = "makespan_ratio"
COMMUNITY_COLS: tuple[str, ...] = (ISR, CSR, SOC_LB, MAKESPAN_LB, SOC_RATIO, MAKESPAN_RATIO)
"""The MAPF community's run metrics (``mrd.analysis.community``)."""

# ---- across runs ---------------------------------------------------------------------------------------
RUNS = "runs"
SUCCESSES = "successes"
SUCCESS_RATE = "success_rate"


@dataclass(frozen=True)
class Metric:
    name: str
    level: str
    """``robot`` (one row per run and robot), ``run`` or ``across`` (groups of runs)."""
    unit: str
    definition: str


METRICS: tuple[Metric, ...] = (
    Metric(REACHED, "robot", "bool", "The robot's last recorded cell p_T is its goal."),
    Metric(
        ARRIVAL_STEP,
        "robot",
        "steps",
        "First step t with p_t = goal and p_s = goal for every s >= t (it arrived for good); "
        "empty when not reached. 0 if it starts on its goal.",
    ),
    Metric(MOVES, "robot", "count", "Steps t < T with p_{t+1} != p_t."),
    Metric(
        WAITS,
        "robot",
        "count",
        "Steps t before the arrival step (before T if not reached) with p_{t+1} = p_t, whatever the "
        "planner called them (wait or stopped); staying on the goal after arrival is not a wait.",
    ),
    Metric(
        LENGTH,
        "robot",
        "cells",
        "Euclidean trajectory length: sum of |p_{t+1} - p_t| (1 straight, sqrt(2) diagonal).",
    ),
    Metric(STRAIGHT_LINE, "robot", "cells", "Euclidean distance from start p_0 to goal."),
    Metric(
        DEVIATION, "robot", "cells", "length - straight_line (the paper's Table 4); empty when not reached."
    ),
    Metric(
        SOLO_LENGTH,
        "robot",
        "cells",
        "Optimal single-robot path length from start to goal on the true map (known and hidden "
        "obstacles), octile costs (1 / sqrt(2)), the run's connectivity, corner cutting only if the run "
        "allows it; inf if no path.",
    ),
    Metric(
        DEVIATION_VS_SOLO,
        "robot",
        "cells",
        "length - solo_length: the price of sharing the map; empty when not reached.",
    ),
    Metric(REPLANS, "robot", "count", "Steps at which the robot's D* Lite expanded at least one vertex."),
    Metric(EXPANSIONS, "robot", "count", "Vertices expanded by the robot's searches over the run."),
    Metric(REPLAN_US, "robot", "us", "Total UpdatePath wall time (not deterministic; never compared)."),
    Metric(
        CONFLICTS,
        "robot, run",
        "count",
        "Conflict events the planner recorded (any type): per robot those in which it is the higher or "
        "the lower robot, per run all of them; conflicts_<type> per type "
        f"({', '.join(CONFLICT_KINDS)}), plus one column per other type a plugin planner records, 0 in "
        "runs without it.",
    ),
    Metric(ROBOTS, "run", "count", "Robots in the run."),
    Metric(STEPS_TAKEN, "run", "steps", "T: the number of recorded steps (trajectories hold T + 1 cells)."),
    Metric(
        SUCCESS,
        "run",
        "bool",
        "Every robot reached its goal and the validator found no violation of any kind (the MAPF "
        "convention: a solution is collision-free); empty when the map is unknown.",
    ),
    Metric(REACHED_ALL, "run", "bool", "Every robot reached its goal, collisions or not."),
    Metric(MAKESPAN, "run", "steps", "max arrival_step over robots; empty unless reached_all."),
    Metric(
        SUM_OF_COSTS,
        "run",
        "steps",
        "Sum of arrival_step over robots (time-based sum of costs: waits before arrival count, "
        "staying at the goal afterwards does not); empty unless reached_all.",
    ),
    Metric(SUM_OF_LENGTHS, "run", "cells", "Sum of length over robots (whether or not they arrived)."),
    Metric(
        COLLISIONS,
        "run",
        "count",
        "vertex + swap + diagonal_crossing violations found by mrd.validate.validate on the recorded "
        "positions; collisions_<kind> for each validator kind (vertex, swap, diagonal_crossing, "
        "obstacle, corner_cutting, jump, out_of_bounds).",
    ),
    Metric(
        ESCAPES,
        "run",
        "count",
        "Escapes started by mrdstar's escape layer (docs/decisions.md): how often the paper's rules alone "
        "would have left robots stuck; 0 for planners without one.",
    ),
    Metric(
        UNRESOLVED,
        "run",
        "count",
        "Deadlock episodes (stall, livelock or revisit) with a robot that is not at its goal at the end of "
        "the run: deadlocks that were never resolved. Episodes whose robots all arrived are only waits "
        "(`resolved` in the deadlocks table).",
    ),
    Metric(STALLS, "run", "count", "Stall episodes (mrd.analysis.deadlocks.stalls)."),
    Metric(LIVELOCKS, "run", "count", "Livelock episodes (mrd.analysis.deadlocks.livelocks)."),
    Metric(
        REVISITS,
        "run",
        "count",
        "(robot, vertex) pairs meeting the paper's deadlock definition (mrd.analysis.deadlocks.revisits).",
    ),
    Metric(
        ISR,
        "run, across",
        "fraction",
        "Individual success rate: robots on their goal at the end (reached) / robots; across runs, its "
        "mean per planner and number of robots.",
    ),
    Metric(
        CSR,
        "run, across",
        "fraction",
        "Complete success rate: 1 if every robot is on its goal at the end (reached_all), else 0; across "
        "runs, its mean (the share of runs that reached all goals). Unlike success, collisions do not count.",
    ),
    Metric(
        SOC_LB,
        "run",
        "steps",
        "Sum over robots of the fewest steps from start to goal alone on the true map, by a breadth-first "
        "search of our own on the run's move graph (connectivity, corner cutting; every move is one step "
        "whatever the cost model); empty without the map or if a goal is unreachable.",
    ),
    Metric(MAKESPAN_LB, "run", "steps", "Max over robots of the same fewest solo steps."),
    Metric(
        SOC_RATIO,
        "run",
        "ratio",
        "sum_of_costs / soc_lb (>= 1, 1 = optimal); empty unless reached_all, or when soc_lb is 0.",
    ),
    Metric(
        MAKESPAN_RATIO,
        "run",
        "ratio",
        "makespan / makespan_lb (>= 1); empty unless reached_all, or when makespan_lb is 0.",
    ),
    Metric(
        FAMILY,
        "across",
        "name",
        "The scenario name without a last '-<variant>', a variant being a heading (n, ne, ..., nw) or a "
        "number; otherwise the whole name (paper/cst2-ne -> paper/cst2, maze-32-32-2-random-1-40 -> "
        "maze-32-32-2-random-1, paper/worked-example stays whole).",
    ),
    Metric(SUCCESS_RATE, "across", "fraction", "successes / runs per planner and number of robots."),
    Metric(RUNS, "across", "count", "Runs in the group."),
)


def metrics_markdown() -> str:
    """The metric table embedded in docs/analysis.md (between the ``metrics-table`` markers)."""
    lines = ["| name | level | unit | definition |", "|---|---|---|---|"]
    for m in METRICS:
        lines.append(f"| `{m.name}` | {m.level} | {m.unit} | {m.definition} |")
    return "\n".join(lines)
