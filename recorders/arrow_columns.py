"""Rerun's columnar layout built directly in Arrow: one record batch per flush for any number of entities
(``Columns``), sent with ``RecordingStream.send_record_batch``.

Why not ``rr.send_columns`` with archetype columns: that builds one call per entity and validates every
component batch in Python, which is slower for the hundreds of per-robot entities of one flush;
``benchmarks/bench_arrow_writer.py`` measures both on the same data at each Rerun upgrade, and
``tests/test_recording.py`` checks that what this module writes reads back exactly like what Rerun's
archetypes write. Datatypes come from Rerun's public component constructors.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import chain

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import rerun as rr

VEC2 = pa.list_(pa.field("item", pa.float32(), nullable=False), 2)
"""Position2D / Vector2D / HalfSize2D: ``fixed_size_list<float32 not null>[2]``."""
STRIP2 = pa.list_(pa.field("item", VEC2, nullable=False))
"""LineStrip2D: ``list<fixed_size_list<float32 not null>[2] not null>``."""


@dataclass(frozen=True)
class Comp:
    """A component as Rerun names it: ``Points2D:positions`` of ``rerun.archetypes.Points2D``, type
    ``rerun.components.Position2D``. Plain values (like ``AnyValues``) have neither archetype nor type."""

    name: str
    archetype: str | None = None
    component_type: str | None = None

    @staticmethod
    def of(archetype: str, field_name: str, component_type: str) -> Comp:
        return Comp(
            f"{archetype}:{field_name}", f"rerun.archetypes.{archetype}", f"rerun.components.{component_type}"
        )


POINTS_POS = Comp.of("Points2D", "positions", "Position2D")
POINTS_CLASS_IDS = Comp.of("Points2D", "class_ids", "ClassId")
POINTS_LABELS = Comp.of("Points2D", "labels", "Text")
POINTS_RADII = Comp.of("Points2D", "radii", "Radius")
POINTS_DRAW_ORDER = Comp.of("Points2D", "draw_order", "DrawOrder")
POINTS_SHOW_LABELS = Comp.of("Points2D", "show_labels", "ShowLabels")
ARROWS_CLASS_IDS = Comp.of("Arrows2D", "class_ids", "ClassId")
ARROWS_DRAW_ORDER = Comp.of("Arrows2D", "draw_order", "DrawOrder")
ARROWS_SHOW_LABELS = Comp.of("Arrows2D", "show_labels", "ShowLabels")
ARROWS_ORIGINS = Comp.of("Arrows2D", "origins", "Position2D")
ARROWS_VECTORS = Comp.of("Arrows2D", "vectors", "Vector2D")
BOXES_CENTERS = Comp.of("Boxes2D", "centers", "Position2D")
BOXES_HALF = Comp.of("Boxes2D", "half_sizes", "HalfSize2D")
BOXES_COLORS = Comp.of("Boxes2D", "colors", "Color")
BOXES_RADII = Comp.of("Boxes2D", "radii", "Radius")
BOXES_LABELS = Comp.of("Boxes2D", "labels", "Text")
STRIPS = Comp.of("LineStrips2D", "strips", "LineStrip2D")
STRIPS_COLORS = Comp.of("LineStrips2D", "colors", "Color")
SCALARS = Comp.of("Scalars", "scalars", "Scalar")
SERIES_COLORS = Comp.of("SeriesLines", "colors", "Color")
SERIES_NAMES = Comp.of("SeriesLines", "names", "Name")
LOG_TEXT = Comp.of("TextLog", "text", "Text")
LOG_LEVEL = Comp.of("TextLog", "level", "TextLogLevel")
TENSOR_DATA = Comp.of("Tensor", "data", "TensorData")

_INDEX_FIELD = pa.field(
    "step", pa.int64(), nullable=False, metadata={b"rerun:kind": b"index", b"rerun:index_name": b"step"}
)


def vec2(xy: npt.NDArray[np.float32]) -> pa.Array:
    """(n, 2) float32 -> Arrow ``VEC2`` array of n instances."""
    flat = pa.array(np.ascontiguousarray(xy, dtype=np.float32).reshape(-1), type=pa.float32())
    return pa.FixedSizeListArray.from_arrays(flat, type=VEC2)


def centres(
    xs: Sequence[int] | npt.NDArray[np.int64], ys: Sequence[int] | npt.NDArray[np.int64]
) -> npt.NDArray[np.float32]:
    """Cells -> cell-centre coordinates (the centre of pixel (x, y) of the map image), (n, 2) float32."""
    out = np.empty((len(xs), 2), dtype=np.float32)
    out[:, 0] = xs
    out[:, 1] = ys
    out += np.float32(0.5)
    return out


def rgba(color: tuple[int, ...]) -> int:
    """Rerun's Color: 0xRRGGBBAA as uint32."""
    r, g, b, *a = color
    return (r << 24) | (g << 16) | (b << 8) | (a[0] if a else 255)


def ints(values: Sequence[int]) -> pa.Array:
    return pa.array(np.asarray(values, dtype=np.int64), type=pa.int64())


def floats(values: Sequence[float]) -> pa.Array:
    return pa.array(np.asarray(values, dtype=np.float64), type=pa.float64())


def strs(values: Sequence[str]) -> pa.Array:
    return pa.array(values, type=pa.string())


@functools.lru_cache(maxsize=16384)
def _field(entity: str, comp: Comp, datatype: pa.DataType) -> pa.Field:
    """The Arrow field of one component column, with Rerun's metadata (cached: the same few hundred
    columns come back in every flush and every run)."""
    md = {
        b"rerun:kind": b"data",
        b"rerun:entity_path": entity.encode(),
        b"rerun:component": comp.name.encode(),
    }
    if comp.archetype is not None:
        md[b"rerun:archetype"] = comp.archetype.encode()
    if comp.component_type is not None:
        md[b"rerun:component_type"] = comp.component_type.encode()
    return pa.field(f"{entity}:{comp.name}", datatype, metadata=md)


@functools.cache
def _tensor_datatype() -> pa.StructType:
    """Rerun's ``TensorData`` Arrow type, read off a tensor built with the public ``rr.Tensor``."""
    (batch,) = rr.Tensor(np.zeros(1, np.float32)).as_component_batches()
    datatype = batch.as_arrow_array().type
    if not isinstance(datatype, pa.StructType):  # a Rerun upgrade changed the layout: fail loudly
        raise TypeError(f"Rerun's TensorData is no longer a struct: {datatype}")
    return datatype


def tensors(values: Sequence[npt.NDArray[np.float32] | npt.NDArray[np.uint16]], dim_names: Sequence[str]
            ) -> pa.Array:  # fmt: skip
    """float32 or uint16 arrays -> Rerun ``TensorData`` (a struct of shape, names and a dense union of
    buffers: each row's buffer is its array's own type, ``F32`` or ``U16``).

    Built directly in Arrow: ``rr.Tensor`` costs ~0.5 ms per tensor, 20 robots x 2 fields a step.
    """
    datatype = _tensor_datatype()
    k = len(values)
    ndim = len(dim_names)
    shape_values = np.asarray([v.shape for v in values], dtype=np.uint64).reshape(-1)
    step = np.arange(0, ndim * (k + 1), ndim, dtype=np.int32)
    shape_t, names_t, buffer_t = (datatype.field(j).type for j in range(3))
    shape = pa.ListArray.from_arrays(pa.array(step), pa.array(shape_values, pa.uint64()), type=shape_t)
    names = pa.ListArray.from_arrays(pa.array(step), pa.array(list(dim_names) * k, pa.string()), type=names_t)
    kinds = {"F32": (np.float32, pa.float32()), "U16": (np.uint16, pa.uint16())}
    type_ids = np.zeros(k, dtype=np.int8)
    offsets = np.zeros(k, dtype=np.int32)
    children = []
    for j, child in enumerate(buffer_t):
        kind = kinds.get(child.name)
        rows = [r for r, v in enumerate(values) if kind is not None and v.dtype == kind[0]]
        if kind is None or not rows:
            children.append(pa.array([], type=child.type))
            continue
        type_ids[rows] = buffer_t.type_codes[j]
        offsets[rows] = np.arange(len(rows), dtype=np.int32)
        sizes = np.zeros(len(rows) + 1, dtype=np.int32)
        np.cumsum([values[r].size for r in rows], out=sizes[1:])
        flat = np.concatenate([values[r].reshape(-1) for r in rows])
        children.append(pa.ListArray.from_arrays(pa.array(sizes), pa.array(flat, kind[1]), type=child.type))
    if any(v.dtype not in (np.float32, np.uint16) for v in values):
        raise TypeError("tensors() takes float32 and uint16 arrays")
    # from_buffers keeps the union's exact type (UnionArray.from_dense drops its children's nullability)
    ids, at = pa.py_buffer(type_ids.tobytes()), pa.py_buffer(offsets.tobytes())
    buffer = pa.Array.from_buffers(buffer_t, k, [None, ids, at], children=children)
    return pa.StructArray.from_arrays([shape, names, buffer], fields=list(datatype))


def cat_ints(lists: Sequence[Sequence[int]]) -> npt.NDArray[np.int64]:
    return np.fromiter(chain.from_iterable(lists), np.int64, sum(len(v) for v in lists))


def slices(array: pa.Array, sizes: Sequence[int]) -> list[pa.Array]:
    """Consecutive zero-copy slices of ``array`` with the given lengths."""
    out, start = [], 0
    for size in sizes:
        out.append(array.slice(start, size))
        start += size
    return out


class Columns:
    """Components of any number of entities on one ``step`` index (or static), sent in one call.

    A component is ``values`` (all instances, flattened) and row offsets (``offsets(counts)``, where
    ``counts[k]`` instances belong to row ``k``; default one each). A row with 0 instances is an empty
    batch, which clears the entity in the viewer at that step.
    """

    def __init__(self, steps: Sequence[int] | None) -> None:
        self.static = steps is None
        self.steps = np.asarray([] if steps is None else steps, dtype=np.int64)
        self.rows = 1 if steps is None else len(self.steps)
        self.fields: list[pa.Field] = []
        self.arrays: list[pa.Array] = []

    def offsets(self, counts: Sequence[int]) -> pa.Array:
        """Row offsets for ``counts`` instances per row, to share between the components of an entity."""
        if len(counts) != self.rows:
            raise ValueError(f"{len(counts)} counts for {self.rows} rows")
        offsets = np.zeros(self.rows + 1, dtype=np.int32)
        np.cumsum(np.asarray(counts, dtype=np.int32), out=offsets[1:])
        return pa.array(offsets, type=pa.int32())

    def add(self, entity: str, comp: Comp, values: pa.Array, offsets: pa.Array | None = None) -> None:
        """One component: ``values`` = all instances; ``offsets`` from ``offsets()``, default one per row."""
        if offsets is None:
            if len(values) != self.rows:
                raise ValueError(f"{entity}:{comp.name}: {len(values)} values for {self.rows} rows")
            column = values  # a plain array: Rerun makes each value a one-instance batch
        else:
            if len(offsets) != self.rows + 1 or offsets[-1].as_py() != len(values):
                raise ValueError(f"{entity}:{comp.name}: offsets do not match {len(values)} values")
            column = pa.ListArray.from_arrays(offsets, values)
        self.fields.append(_field(entity, comp, column.type))
        self.arrays.append(column)

    def extend(self, other: Columns) -> None:
        """Add ``other``'s components (on the same steps: one batch instead of two)."""
        if other.static != self.static or not np.array_equal(other.steps, self.steps):
            raise ValueError("only columns on the same steps can be sent as one batch")
        self.fields += other.fields
        self.arrays += other.arrays

    def send(self, rec: rr.RecordingStream) -> None:
        if not self.arrays or self.rows == 0:
            return
        if self.static:
            batch = pa.RecordBatch.from_arrays(self.arrays, schema=pa.schema(self.fields))
            rec.send_record_batch(batch, index=None)
        else:
            batch = pa.RecordBatch.from_arrays(
                [pa.array(self.steps, type=pa.int64()), *self.arrays],
                schema=pa.schema([_INDEX_FIELD, *self.fields]),
            )
            rec.send_record_batch(batch)
