"""Two sets of runs side by side: the paper's Tables 3 and 4 (``mrd compare``)."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import pandas as pd
from mrd.analysis import names as n
from mrd.analysis.output import _fmt, natural_key

from mrd.errors import MrdError

if TYPE_CHECKING:
    from mrd.analysis.report import Analysis


def _labels(a: Analysis, b: Analysis, names: tuple[str, str]) -> tuple[str, str]:
    pa_, pb = (sorted(x.run_table[n.PLANNER].astype(str).unique()) for x in (a, b))
    la = pa_[0] if len(pa_) == 1 else names[0]
    lb = pb[0] if len(pb) == 1 else names[1]
    if la == lb:
        la, lb = names
    if la == lb:
        la, lb = f"{la} (A)", f"{lb} (B)"
    return la, lb


def select_planner(an: Analysis, planner: str) -> Analysis:
    """The runs of one planner (e.g. to compare two planners recorded into one batch folder)."""
    runs = set(an.run_table.loc[an.run_table[n.PLANNER].astype(str) == planner, n.RUN])
    return replace(
        an,
        robot_table=an.robot_table[an.robot_table[n.RUN].isin(runs)].reset_index(drop=True),
        run_table=an.run_table[an.run_table[n.RUN].isin(runs)].reset_index(drop=True),
    )


def _one_run_per_key(x: Analysis, name: str) -> None:
    """A side of a comparison must hold one planner and one run per (scenario, seed); MrdError if not."""
    rt = x.run_table
    if rt.empty:
        return
    planners = sorted(rt[n.PLANNER].astype(str).unique())
    if len(planners) > 1:
        raise MrdError(
            f"{name} holds runs of {len(planners)} planners ({', '.join(planners)}): a comparison needs "
            "one planner per side; to compare two planners recorded into one folder, use "
            "`mrd compare DIR --planners A,B`"
        )
    dup = rt[rt.duplicated([n.SCENARIO, n.SEED], keep=False)]
    if not dup.empty:
        counts = dup.groupby([n.SCENARIO, n.SEED], sort=True).size()
        (scenario, seed), k = next(iter(counts.items()))
        more = f" (and {len(counts) - 1} more scenario and seed pairs)" if len(counts) > 1 else ""
        raise MrdError(
            f"{name} holds {k} runs of scenario {scenario} seed {seed}{more}: a comparison needs one run "
            "per scenario and seed on each side (keep runs of different settings in different folders)"
        )


def compare(a: Analysis, b: Analysis, names: tuple[str, str] = ("A", "B")) -> dict[str, pd.DataFrame]:
    """Two sets of runs side by side on the scenarios (and seeds) both contain.

    ``length`` and ``deviation``: one row per scenario and robot id, one column per side (Tables 3 and 4
    of the paper); a robot that never moved on a side has no value there (its 0 would read as "shorter")
    and is left out of that side's means, like one that never arrived; ``runs``: success, makespan,
    collisions and deadlocks per scenario and side. Scenarios present on one side only are listed in
    ``unmatched``. Each side must hold one planner and at most one
    run per (scenario, seed), else ``MrdError`` (``select_planner`` picks one planner's runs).
    """
    for x, name in ((a, names[0]), (b, names[1])):
        _one_run_per_key(x, name)
    la, lb = _labels(a, b, names)
    key = [n.SCENARIO, n.SEED]

    def robots(x: Analysis) -> pd.DataFrame:
        r = x.robot_table.merge(x.run_table[[n.RUN, *key]], on=n.RUN)
        still = r[n.MOVES].fillna(0).to_numpy() == 0  # never moved: no comparable length or deviation
        return r.assign(**{c: r[c].mask(still) for c in (n.LENGTH, n.DEVIATION)})

    ra, rb = robots(a), robots(b)
    both = ra.merge(rb, on=[*key, n.ROBOT_ID], suffixes=("_a", "_b"))
    tables: dict[str, pd.DataFrame] = {}
    for metric in (n.LENGTH, n.DEVIATION):
        t = both[[*key, n.ROBOT_ID, f"{metric}_a", f"{metric}_b"]].rename(
            columns={f"{metric}_a": la, f"{metric}_b": lb, n.ROBOT_ID: "robot"}
        )
        t[f"{lb} - {la}"] = t[lb] - t[la]
        t = t.sort_values([*key, "robot"], key=lambda c: c.map(natural_key) if c.name == "robot" else c)
        tables[metric] = t.reset_index(drop=True)
    cols = [
        n.SUCCESS,
        n.MAKESPAN,
        n.SUM_OF_COSTS,
        n.SUM_OF_LENGTHS,
        n.COLLISIONS,
        n.STALLS,
        n.LIVELOCKS,
        n.REVISITS,
    ]
    ta = a.run_table[[*key, *cols]]
    tb = b.run_table[[*key, *cols]]
    common = ta[key].merge(tb[key], on=key)
    sides = [t.merge(common, on=key).assign(planner=label) for t, label in ((ta, la), (tb, lb))]
    runs = pd.concat([sd.assign(_side=i) for i, sd in enumerate(sides)], ignore_index=True)
    runs = runs.sort_values([*key, "_side"], kind="stable")[[*key, "planner", *cols]]
    tables["runs"] = runs.reset_index(drop=True)
    summary = []
    for label, side, rob in ((la, sides[0], ra), (lb, sides[1], rb)):
        rob = rob.merge(common, on=key)
        # a robot that never arrived, or never moved, has no comparable length
        home = rob[rob[n.REACHED].astype(bool) & (rob[n.MOVES].fillna(0).to_numpy() > 0)]
        summary.append(
            {
                "planner": label,
                n.RUNS: len(side),
                n.SUCCESS_RATE: side[n.SUCCESS].mean(),
                "robots arrived": f"{int(rob[n.REACHED].astype(bool).sum())}/{len(rob)}",
                "moved and arrived": len(home),
                f"mean {n.LENGTH}": home[n.LENGTH].mean(),
                f"mean {n.DEVIATION}": home[n.DEVIATION].mean(),
                n.COLLISIONS: int(side[n.COLLISIONS].sum()),
                "deadlocks": int(side[[n.STALLS, n.LIVELOCKS, n.REVISITS]].to_numpy().sum()),
            }
        )
    tables["summary"] = pd.DataFrame(summary)
    ka = set(map(tuple, ta[key].to_numpy().tolist()))
    kb = set(map(tuple, tb[key].to_numpy().tolist()))
    un = [(s, sd, la) for s, sd in sorted(ka - kb)] + [(s, sd, lb) for s, sd in sorted(kb - ka)]
    tables["unmatched"] = pd.DataFrame(un, columns=[n.SCENARIO, n.SEED, "only in"])
    return tables


def compare_text(tables: dict[str, pd.DataFrame]) -> str:
    parts = [
        "Trajectory length per robot (cf. the paper's Table 3)\n" + _fmt(tables[n.LENGTH]),
        "\nDeviation = length - straight-line distance start->goal (cf. Table 4)\n"
        + _fmt(tables[n.DEVIATION]),
        "\nSuccess, collisions (validator) and deadlocks per scenario\n" + _fmt(tables["runs"]),
        "\nSummary over the common scenarios (means over the robots that moved and arrived; a robot that "
        "never moved shows - above)\n" + _fmt(tables["summary"]),
    ]
    if not tables["unmatched"].empty:
        parts.append("\nScenarios on one side only\n" + _fmt(tables["unmatched"]))
    return "\n".join(parts)
