"""``/world/auv_fill`` (docs/recording-schema.md): every robot's AUVs as translucent filled squares in its
colour, drawn as one segmentation image at map resolution above the map (issue 21: Rerun's ``Boxes2D``
has no fill in 2D, and thick lines lost some robots' AUVs in the software renderer). A row only where the
image changes. Part of the ``Auvs`` channel (it owns the cells), so the recorder's channel list is the
same; ``log_static`` is called with the other static entities."""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Literal

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import rerun as rr

from mrd import schema_viewer as viewer_schema
from mrd.palette import robot_rgb

from .arrow_columns import Columns
from .channels import RunInfo, comp
from .style import AUV_FILL_OPACITY, AUV_SEVERAL_COLOR

FILL_DRAW_ORDER = -5.0


def fill_dtype(n: int) -> type[np.unsignedinteger]:
    """The class ids' type: ``N + 2`` classes (none, one per robot, several robots)."""
    return np.uint8 if n + 1 <= 255 else np.uint16


def fill_cells(width: int, n: int, robots: npt.NDArray[np.int64], xs: npt.NDArray[np.int64],
               ys: npt.NDArray[np.int64]) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:  # fmt: skip
    """The cells of one step's AUVs (``robots[k]`` has an AUV at ``(xs[k], ys[k])``) as sorted flat indices
    ``y * width + x`` and their classes: ``i + 1`` where only robot ``i`` has one, ``n + 1`` where two or
    more robots have one. Only the AUVs are touched (a 256 x 256 map has 65,536 cells, a step ~100 AUVs)."""
    flat = ys * width + xs
    order = np.lexsort((robots, flat))
    cells, owners = flat[order], robots[order]
    first = np.ones(len(cells), dtype=bool)
    first[1:] = cells[1:] != cells[:-1]
    last = np.ones(len(cells), dtype=bool)
    last[:-1] = first[1:]
    lo, hi = owners[first], owners[last]
    return cells[first], np.where(lo == hi, lo + 1, n + 1)


def fill_image(width: int, height: int, n: int, robots: npt.NDArray[np.int64], xs: npt.NDArray[np.int64],
               ys: npt.NDArray[np.int64]) -> npt.NDArray[np.unsignedinteger]:  # fmt: skip
    """The ``[y, x]`` class ids of one step's AUVs (``fill_cells``; 0 where none)."""
    return _image(width, height, n, *fill_cells(width, n, robots, xs, ys))


def _image(width: int, height: int, n: int, cells: npt.NDArray[np.int64],
           classes: npt.NDArray[np.int64]) -> npt.NDArray[np.unsignedinteger]:  # fmt: skip
    image = np.zeros(width * height, dtype=fill_dtype(n))
    image[cells] = classes
    return image.reshape(height, width)


def log_static(rec: rr.RecordingStream, info: RunInfo) -> None:
    """The classes (robot colours), the image format, its opacity (``AUV_FILL_OPACITY``) and draw order."""
    classes = [rr.AnnotationInfo(id=0, label="", color=(0, 0, 0, 0))]
    classes += [
        rr.AnnotationInfo(id=i + 1, label=f"AUV of {info.ids[i]}", color=robot_rgb(i))
        for i in range(info.n)
    ]
    classes.append(rr.AnnotationInfo(id=info.n + 1, label="AUV of several robots", color=AUV_SEVERAL_COLOR))
    path = viewer_schema.AUV_FILL_ENTITY.path
    rec.log(path, rr.AnnotationContext(classes), static=True)
    datatype: Literal["U8", "U16"] = "U8" if fill_dtype(info.n) is np.uint8 else "U16"
    fmt = rr.components.ImageFormat(width=info.width, height=info.height, channel_datatype=datatype)
    image = rr.SegmentationImage.from_fields(format=fmt, opacity=AUV_FILL_OPACITY, draw_order=FILL_DRAW_ORDER)
    rec.log(path, image, static=True)


class AuvFill:
    """Rows of ``/world/auv_fill``: ``row`` takes each step's AUVs; a row is kept where the image differs
    from the previous one (the last image carries over flushes; before the first row, no AUVs)."""

    entity = viewer_schema.AUV_FILL_ENTITY

    def __init__(self, info: RunInfo) -> None:
        self.info = info
        self.last = (np.zeros(0, np.int64), np.zeros(0, np.int64))
        self.steps: list[int] = []
        self.images: list[bytes] = []

    def row(self, step: int, robots: Sequence[int], xs: Sequence[int], ys: Sequence[int]) -> None:
        info = self.info
        cells, classes = fill_cells(info.width, info.n, np.asarray(robots, np.int64),
                                    np.asarray(xs, np.int64), np.asarray(ys, np.int64))  # fmt: skip
        if np.array_equal(cells, self.last[0]) and np.array_equal(classes, self.last[1]):
            return
        self.steps.append(step)
        self.images.append(_image(info.width, info.height, info.n, cells, classes).tobytes())
        self.last = (cells, classes)

    def columns(self) -> list[Columns]:
        if not self.steps:
            return []
        e, cols = self.entity, Columns(self.steps)
        size = len(self.images[0])
        offsets = pa.array(np.arange(0, size * (len(self.images) + 1), size, dtype=np.int32))
        data = pa.array(np.frombuffer(b"".join(self.images), dtype=np.uint8), type=pa.uint8())
        blobs = pa.ListArray.from_arrays(offsets, data, type=_blob_type())
        # one blob per row (a plain column of a list type would be read as a batch of bytes)
        cols.add(e.path, comp(e["SegmentationImage:buffer"]), blobs, cols.offsets([1] * len(self.images)))
        self.steps, self.images = [], []
        return [cols]


@functools.cache
def _blob_type() -> pa.DataType:
    """Rerun's ``ImageBuffer`` Arrow type, read off a public ``rr.SegmentationImage``."""
    image = rr.SegmentationImage(np.zeros((1, 1), np.uint8))
    for batch in image.as_component_batches():
        if batch.component_descriptor().component == "SegmentationImage:buffer":
            return batch.as_arrow_array().type
    raise TypeError("rr.SegmentationImage has no buffer component")  # a Rerun upgrade changed it
