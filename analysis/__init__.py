"""Offline analysis of stored runs (docs/analysis.md): everything is computed from ``.rrd`` files alone.

``load`` reads recordings into one ``tables.RunTables`` (``read``: files and chunks; ``decode_bulk``:
chunks -> columns; ``from_events`` builds the same tables from a run's events), ``metrics``,
``per_run`` and ``deadlocks`` compute from tables, ``report`` joins them (``output``: JSON and text;
``compare``: comparisons), ``plot`` draws figures, ``names`` holds every column name.
"""
