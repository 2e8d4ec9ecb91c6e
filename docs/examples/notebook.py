# %% [markdown]
# # mrd in a notebook: run, record, analyse, compare
#
# Cells (`# %%`) for Jupyter (jupytext) or VS Code; `python docs/examples/notebook.py` runs it whole
# (tests/test_docs_examples.py does, in a scratch folder). It writes `notebook-runs/` in the current folder.

# %%
from pathlib import Path

from mrd.analysis.report import analyze_files
from mrd.recorders import RerunRecorder, record_run

from mrd.scenario_files import list_scenarios, load_scenario
from mrd.simulate import iter_run, run
from mrd.validate import validate

# %% [markdown]
# One run in memory: the outcome and the validator's verdict, from the positions alone.

# %%
scenario = load_scenario("paper/demo")
result = run(scenario, "mrdstar")
report = validate(result.trajectories, scenario.obstacles(), scenario.model)
print(result.end.status, result.end.steps, "steps;", "violations:", sum(report.counts().values()))
assert result.end.status == "solved" and sum(report.counts().values()) == 0

# %% [markdown]
# Record three CST scenes with two planners into one folder (a 4-connected copy too).

# %%
out = Path("notebook-runs")
out.mkdir(exist_ok=True)
scenes = list_scenarios("paper/cst3-*")[:3]
for name in scenes:
    sc = load_scenario(name)
    for planner in ("mrdstar", "naive"):
        for conn in (8, 4):
            stem = f"{name.replace('/', '-')}-{planner}-c{conn}"
            events = iter_run(sc.with_settings(connectivity=conn), planner)
            record_run(events, RerunRecorder(out / f"{stem}.rrd", detail="summary"))

# %% [markdown]
# Analyse the folder: one row per run, with the community's metrics (ISR, CSR, SoC / lower bound).

# %%
analysis = analyze_files([out])
table = analysis.run_table
cols = ["run", "success", "isr", "csr", "sum_of_costs", "soc_lb", "soc_ratio", "collisions"]  # run: the stem
print(table[cols].to_string(index=False))
assert len(table) == len(scenes) * 4

# %% [markdown]
# Per planner: mean ISR, CSR and SoC ratio over the runs (a run that did not bring every robot home has
# no SoC, so no ratio: the mean is over the others).

# %%
summary = table.groupby("planner")[["isr", "csr", "soc_ratio"]].mean()
print(summary)
assert (table["soc_ratio"].dropna() >= 1).all()  # a lower bound is a lower bound
