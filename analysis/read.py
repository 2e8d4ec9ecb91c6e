"""Reading mrd ``.rrd`` recordings: files, their chunks and the Rerun SDK (no decoding into tables here:
``mrd.analysis.decode``).

One pass over a file's chunks with the SDK's RRD reader (no viewer, no server), keeping only the entities
and components the caller asks for. Anything that is not a complete mrd recording of a schema version we
know is refused with a ``RecordingError`` naming the file, because metrics computed from half a run look
just like real ones.
"""

from __future__ import annotations

import os
import shlex
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa
from mrd.analysis import names as n
from mrd.analysis import reading

from mrd import schema
from mrd.errors import MrdError, shown

_UNUSED = ("/path", "/auv", "/belief", "/g", "/rhs")


class RecordingError(MrdError):
    """A file is not a complete, readable mrd recording of a supported schema version."""

    def __init__(self, file: str | os.PathLike[str], reason: str) -> None:
        self.file = str(file)
        self.reason = reason
        super().__init__(f"{shown(file)}: {reason}")

    def __reduce__(self) -> tuple[type[RecordingError], tuple[str, str]]:
        # rebuilt from (file, reason) when sent back from a worker process
        return (type(self), (self.file, self.reason))


def _open(path: Path) -> Any:
    """A reader of the file (opening reads its footer), through the SDK's public ``rr.chunk.RrdReader``."""
    import rerun as rr

    reading.now_reading(path)  # a supervisor names this file if the SDK aborts the process on it
    return rr.chunk.RrdReader(str(path))


def _chunks(reader: Any, content: Sequence[str], components: Sequence[str] | None) -> list[Any]:
    """The analysed chunks of the file's first recording, decoded by the SDK (entities and components
    nobody reads are dropped before they are converted to Arrow; ``components`` None: all of them)."""
    # through the footer's manifest: only the chunks asked for are decoded (a sequential scan decodes every
    # chunk, and Rerun 0.41 aborts the process on some damaged ones: a fuzz case)
    return list(reader.store().stream().filter(content=content, components=components).to_chunks())


def _has_footer(path: Path) -> bool:
    """Whether the file ends with an RRD footer (``schema.RRD_FOOTER_MAGIC`` and a 4-byte version), read
    from its bytes: the writer writes it last, so a truncated or unfinished file has none."""
    try:
        with open(path, "rb") as fh:
            size = fh.seek(0, os.SEEK_END)
            if size < 12:
                return False
            fh.seek(size - 12)
            return fh.read(8) == schema.RRD_FOOTER_MAGIC
    except OSError:
        return False


def _read_chunks(
    path: Path, content: Sequence[str], components: Sequence[str] | None
) -> tuple[dict[str, dict[str, Any]], dict[str, list[pa.RecordBatch]]]:
    """Static components per entity and temporal record batches per entity, in one sequential scan.

    Static components are Python values, except the map's, which stay Arrow scalars (a map can have
    millions of cells)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the SDK warns on footer-less files: checked from the bytes below
        try:
            reader = _open(path)
        except Exception as exc:  # the SDK raises various types for garbage input
            raise _unreadable(path, exc) from None
    # A finished mrd file always ends with a footer (the recorder writes it whole or not at all), so no
    # footer = truncated or unfinished.
    if not _has_footer(path):
        raise RecordingError(path, "truncated or unfinished recording: the file has no footer")
    try:
        static: dict[str, dict[str, Any]] = {}
        temporal: dict[str, list[pa.RecordBatch]] = {}
        for chunk in _chunks(reader, content, components):
            entity = chunk.entity_path
            if entity.endswith(_UNUSED):
                continue  # planned paths, AUV boxes, beliefs, fields: drawn by the viewer, not analysed
            rb = chunk.to_record_batch()
            if chunk.is_static:
                comps = static.setdefault(entity, {})
                last = rb.num_rows - 1
                for f in rb.schema:
                    if (f.metadata or {}).get(b"rerun:kind") == b"data":
                        value = rb.column(f.name)[last]
                        comps[f.name] = value if entity == schema.MAP else value.as_py()
            elif rb.schema.get_field_index(n.STEP) >= 0:
                temporal.setdefault(entity, []).append(rb)
    except Exception as exc:
        raise _unreadable(path, exc) from None
    if schema.POSITIONS in temporal:  # schema 2 keeps the positions batch outside /world: the same table
        temporal[schema.ROBOTS] = temporal.pop(schema.POSITIONS)
    return static, temporal


def _unreadable(path: Path, exc: BaseException) -> RecordingError:
    """The SDK could not read the file. One that starts like an ``.rrd`` may come from a Rerun too old for
    this one (Rerun 0.47 migrates 0.41 files itself while loading, docs/recording-schema.md): the error
    names the command that rewrites such a file in the current format."""
    reason = f"not a readable .rrd file ({_short(exc, path)})"
    try:
        with open(path, "rb") as fh:
            rrd = fh.read(len(schema.RRD_HEADER_MAGIC)) == schema.RRD_HEADER_MAGIC
    except OSError:
        rrd = False
    if rrd:
        reason += f"; if an older Rerun wrote it, `rerun rrd migrate {shlex.quote(str(path))}` converts it"
    return RecordingError(path, reason)


def _application_id(path: Path) -> str | None:
    """Application id of the first recording (only for error messages)."""
    try:
        import rerun as rr

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            stores = rr.chunk.RrdReader(str(path)).recordings()
        return stores[0].application_id if stores else None
    except Exception:
        return None


def _short(exc: BaseException, path: Path | None = None) -> str:
    """First line of an SDK error, without the file name it repeats (the RecordingError names it)."""
    text = str(exc).strip().splitlines()
    line = text[0] if text else type(exc).__name__
    if path is not None:
        line = line.replace(f"Failed to read RRD file at {path}: ", "").replace(str(path), "the file")
    return line[:200]


def _prop(props: dict[str, Any], name: str, path: Path, many: bool = False) -> Any:
    if name not in props or props[name] is None:
        raise RecordingError(path, f"property {name!r} missing from {schema.PROPERTIES}")
    value = props[name]
    return list(value) if many else (value[0] if value else None)


@dataclass
class ReadFile:
    """One complete mrd recording of a known schema version, read but not decoded yet."""

    p: Path
    run: str
    props: dict[str, Any]
    static: dict[str, dict[str, Any]]
    temporal: dict[str, list[pa.RecordBatch]]


def gather(
    p: Path, run: str | None, content: Sequence[str], components: Sequence[str] | None
) -> ReadFile:
    """Read one file's chunks (``content`` entities, ``components``): a complete mrd recording of a known
    schema version, or a RecordingError saying what it is instead."""
    if not p.is_file():
        raise RecordingError(p, "no such file" if not p.exists() else "not a file")
    static, temporal = _read_chunks(p, content, components)
    props = static.get(schema.PROPERTIES)
    if not props:
        if not static and not temporal and _application_id(p) is None:
            raise RecordingError(p, "the file holds no recording")
        raise RecordingError(
            p,
            f"not an mrd recording (application id {_application_id(p)!r}, no {schema.PROPERTIES} "
            "properties)",
        )
    version = _prop(props, "schema_version", p)
    if version not in schema.READABLE_SCHEMA_VERSIONS:
        raise RecordingError(
            p,
            f"schema version {version} is not supported (this mrd reads "
            f"{', '.join(map(str, schema.READABLE_SCHEMA_VERSIONS))})",
        )
    if "status" not in props:
        raise RecordingError(p, "incomplete run: the end-of-run properties (status, steps) are missing")
    return ReadFile(p, run or p.stem, props, static, temporal)


def find_recordings(paths: Iterable[str | os.PathLike[str]]) -> tuple[list[Path], list[Path]]:
    """Expand arguments into .rrd files: (files named explicitly, files found in directories, sorted)."""
    explicit: list[Path] = []
    found: list[Path] = []
    for raw in paths:
        p = Path(raw)
        if p.is_dir():
            found.extend(sorted(q for q in p.rglob("*.rrd") if q.is_file() and not q.name.startswith(".")))
        else:
            explicit.append(p)
    return explicit, found


def run_keys(files: Sequence[Path]) -> list[str]:
    """Run keys: file stems, or the full paths for stems that occur more than once."""
    stems = [f.stem for f in files]
    dup = {s for s in stems if stems.count(s) > 1} if len(set(stems)) < len(stems) else set()
    return [str(f) if f.stem in dup else f.stem for f in files]

