"""Offline analysis of stored runs (docs/analysis.md): everything is computed from ``.rrd`` files alone.

``load`` reads recordings into tables, ``metrics`` and ``deadlocks`` compute from tables, ``report`` joins
them (JSON, text, comparisons), ``plot`` draws figures, ``names`` holds every column name.
"""
