"""Block-drawn standard normals from per-environment generators.

Every environment owns its generators (spawned from ``reset(seed=...)``). Drawing a few
numbers per step from each costs a Python call per step, so each stream draws a block of
steps at once; the compiled step kernel reads row ``cursor[i]`` of environment ``i``'s
block and advances the cursor. A single environment and environment ``i`` of a vector
environment draw in exactly the same way, which makes them reproduce each other bit for
bit.
"""

from __future__ import annotations

import numpy as np

#: Steps drawn per block (the stream does not depend on it; memory and call count do).
BLOCK = 32


class NormalStream:
    """Standard-normal rows of fixed ``width`` for ``num`` environments.

    Attributes:
        buffer: (num, block, width) draws; the kernel reads ``buffer[i, cursor[i]]``.
        cursor: (num,) next unread row per environment; the kernel increments it.
    """

    def __init__(self, num: int, width: int, block: int = BLOCK) -> None:
        self.width = width
        self.block = block
        self.buffer = np.zeros((num, block, max(width, 1)))
        self.cursor = np.full(num, block, dtype=np.int64)
        self._generators: list[np.random.Generator | None] = [None] * num
        self._headroom = 0  # rows every environment still has unread

    def seed(self, index: int, generator: np.random.Generator) -> None:
        """Give environment ``index`` a fresh generator (on its reset)."""
        self._generators[index] = generator
        self.cursor[index] = self.block
        self._headroom = 0

    def reserve(self, rows: int) -> None:
        """Make sure every environment has ``rows`` unread rows (refilling stale blocks).

        Call once before each kernel call that consumes ``rows`` rows per environment.
        """
        if self.width == 0:
            return
        if self._headroom < rows:
            for i in np.flatnonzero(self.cursor > self.block - rows):
                self._refill(int(i))
            self._headroom = self.block - int(self.cursor.max())
        self._headroom -= rows

    def take(self, index: int) -> np.ndarray:
        """Consume and return one row of environment ``index`` (outside the kernel)."""
        if self.cursor[index] >= self.block:
            self._refill(index)
        row = self.buffer[index, self.cursor[index], :self.width].copy()
        self.cursor[index] += 1
        self._headroom = 0
        return row

    def _refill(self, index: int) -> None:
        gen = self._generators[index]
        if gen is None:
            raise RuntimeError("NormalStream: environment was never seeded (reset first)")
        # Keep the unread tail so that the stream does not depend on where blocks end;
        # the fresh rows are drawn in place (the same numbers as a new array would get).
        rows = self.buffer[index, :, :self.width]  # (block, width); width 0 draws nothing
        keep = self.block - int(self.cursor[index])
        if keep:
            rows[:keep] = rows[self.block - keep:].copy()
        if self.width:
            gen.standard_normal(out=rows[keep:])
        self.cursor[index] = 0
