"""Run with the base worktree's venv (c639d5e, schema 2, rerun-sdk 0.47) inside the output folder."""
import rerun as rr
from mrd.recorders import RerunRecorder, record_run

from mrd import schema
from mrd.scenario_files import load_scenario
from mrd.simulate import iter_run

assert rr.__version__.startswith("0.47") and schema.SCHEMA_VERSION == 2
for scene, planner, detail, flush, out in [
    ("paper/demo", "mrdstar", "summary", 1024, "demo047-summary.rrd"),
    ("paper/demo", "mrdstar", "standard", 1024, "demo047-standard.rrd"),
    ("paper/demo", "mrdstar", "full", 1024, "demo047-full.rrd"),
    ("paper/demo", "mrdstar", "standard", 5, "demo047-standard-split.rrd"),
    ("deadlock/door-2", "mrdstar", "summary", 1024, "door2-047-summary.rrd"),
]:
    sc = load_scenario(scene)
    events = iter_run(sc, planner, capture_fields=detail == "full", plans=detail != "summary")
    record_run(events, RerunRecorder(out, detail, flush_every=flush, recording_id=out.removesuffix(".rrd")))
