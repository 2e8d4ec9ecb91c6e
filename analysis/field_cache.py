"""A cache of per-map fields (distance fields of analysis), bounded in bytes rather than entries.

One field of an 8192x8192 map alone is 512 MiB, so a count of entries says nothing about memory. The key of
a field holds its map's mask bytes, which count too. Least recently used fields go first; a field larger
than the bound is returned and not kept."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

import numpy as np

K = TypeVar("K", bound=Hashable)
F = TypeVar("F", bound=np.ndarray)


class FieldCache(Generic[K, F]):
    """``get(key, extra_bytes, compute)``: the cached field of ``key``, else ``compute()`` kept while the
    fields and their ``extra_bytes`` (the key's mask) stay within ``limit`` bytes."""

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self.bytes = 0
        self._fields: OrderedDict[K, tuple[F, int]] = OrderedDict()

    def __len__(self) -> int:
        return len(self._fields)

    def get(self, key: K, extra_bytes: int, compute: Callable[[], F]) -> F:
        hit = self._fields.get(key)
        if hit is not None:
            self._fields.move_to_end(key)
            return hit[0]
        field = compute()
        size = field.nbytes + extra_bytes
        if size <= self.limit:
            while self._fields and self.bytes + size > self.limit:
                _, (_, old) = self._fields.popitem(last=False)
                self.bytes -= old
            self._fields[key] = (field, size)
            self.bytes += size
        return field
