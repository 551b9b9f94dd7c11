"""Block-drawn standard normals from per-environment generators.

Every environment owns its generators (spawned from ``reset(seed=...)``). Drawing a few
numbers per step from each costs a Python call per step, so each stream draws a block of
steps at once; the compiled step kernel reads row ``cursor[i]`` of environment ``i``'s
block and advances the cursor. A single environment and environment ``i`` of a vector
environment draw in exactly the same way, which makes them reproduce each other bit for
bit.

The blocks are drawn by a compiled copy of NumPy's own algorithm (:func:`pcg64_next`,
:func:`standard_normal`): the PCG64 bit generator and the 256-step ziggurat of
``Generator.standard_normal``, with NumPy's tables (as numba's port of them holds them).
The numbers are NumPy's, bit for bit (a test checks 150,000 draws per stream against
NumPy's), at half the cost per number, and the blocks of many environments are drawn in
parallel threads. Generators on another bit generator than PCG64 are drawn by NumPy
itself.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange
from numba.np.random._constants import (
    fi_double,
    ki_double,
    wi_double,
    ziggurat_nor_inv_r,
    ziggurat_nor_r,
)

#: Steps drawn per block (the stream does not depend on it; memory and call count do).
BLOCK = 32
#: From this many blocks to draw on, they are drawn in parallel threads.
PARALLEL_BLOCKS = 64

# PCG64 (NumPy's default bit generator): a 128-bit LCG with NumPy's multiplier and the
# XSL-RR output, in 64-bit halves. Every constant is a uint64 so that numba keeps the
# arithmetic in unsigned 64 bits (mixing in a signed integer would make it float).
_MULTIPLIER = 0x2360ED051FC65DA44385DF649FCCF645
_MUL_HI, _MUL_LO = np.uint64(_MULTIPLIER >> 64), np.uint64(_MULTIPLIER & (2**64 - 1))
_LOW32 = np.uint64(0xFFFFFFFF)
_U0, _U1, _U8, _U11 = np.uint64(0), np.uint64(1), np.uint64(8), np.uint64(11)
_U32, _U58, _U63, _U64 = np.uint64(32), np.uint64(58), np.uint64(63), np.uint64(64)
_BYTE, _MANTISSA = np.uint64(0xFF), np.uint64(0x000FFFFFFFFFFFFF)
_TWO_TO_MINUS_53 = 1.0 / 9007199254740992.0


@njit(cache=True, inline="always")
def pcg64_next(state: np.ndarray, i: int) -> np.uint64:
    """The next 64 bits of PCG64 ``state[i]`` = (state high, low, increment high, low)
    (uint64 words), which it advances: NumPy's ``PCG64.random_raw``."""
    hi, lo, inc_hi, inc_lo = state[i, 0], state[i, 1], state[i, 2], state[i, 3]
    # state * multiplier mod 2^128: the full product of the low words from 32-bit halves.
    a0, a1, b0, b1 = lo & _LOW32, lo >> _U32, _MUL_LO & _LOW32, _MUL_LO >> _U32
    p00, p01, p10 = a0 * b0, a0 * b1, a1 * b0
    mid = (p00 >> _U32) + (p01 & _LOW32) + (p10 & _LOW32)
    low = (p00 & _LOW32) | (mid << _U32)
    high = (a1 * b1 + (p01 >> _U32) + (p10 >> _U32) + (mid >> _U32)
            + hi * _MUL_LO + lo * _MUL_HI)
    new_lo = low + inc_lo
    new_hi = high + inc_hi + (_U1 if new_lo < low else _U0)
    state[i, 0], state[i, 1] = new_hi, new_lo
    x = new_hi ^ new_lo
    rot = new_hi >> _U58
    return (x >> rot) | (x << ((_U64 - rot) & _U63))


@njit(cache=True, inline="always")
def _next_double(state: np.ndarray, i: int) -> float:
    """A uniform double in [0, 1) from 53 bits (NumPy's ``next_double``)."""
    return float(pcg64_next(state, i) >> _U11) * _TWO_TO_MINUS_53


@njit(cache=True, inline="always")
def standard_normal(state: np.ndarray, i: int) -> float:
    """A standard normal from PCG64 ``state[i]``: NumPy's ziggurat (``random_standard_normal``),
    the same number for the same state."""
    while True:
        r = pcg64_next(state, i)
        idx = r & _BYTE
        r >>= _U8
        rabs = (r >> _U1) & _MANTISSA
        x = float(rabs) * wi_double[idx]
        if r & _U1:
            x = -x
        if rabs < ki_double[idx]:
            return x  # 99.3 % of draws
        if idx == 0:  # the tail beyond the base strip
            while True:
                xx = -ziggurat_nor_inv_r * np.log1p(-_next_double(state, i))
                yy = -np.log1p(-_next_double(state, i))
                if yy + yy > xx * xx:
                    return -(ziggurat_nor_r + xx) if (rabs >> _U8) & _U1 else ziggurat_nor_r + xx
        elif ((fi_double[idx - _U1] - fi_double[idx]) * _next_double(state, i) + fi_double[idx]
              < np.exp(-0.5 * x * x)):
            return x


@njit(cache=True)
def _draw_block(state: np.ndarray, buffer: np.ndarray, cursor: np.ndarray, i: int,
                width: int) -> None:
    """Refill environment ``i``'s block: its unread rows moved to the front, fresh rows
    drawn after them in row-major order (as ``Generator.standard_normal(out=...)``)."""
    block = buffer.shape[1]
    keep = block - cursor[i]
    for r in range(keep):
        for c in range(width):
            buffer[i, r, c] = buffer[i, block - keep + r, c]
    for r in range(keep, block):
        for c in range(width):
            buffer[i, r, c] = standard_normal(state, i)
    cursor[i] = 0


@njit(cache=True)
def _draw_blocks(state: np.ndarray, buffer: np.ndarray, cursor: np.ndarray, rows: np.ndarray,
                 width: int) -> None:
    """:func:`_draw_block` for each environment of ``rows``."""
    for k in range(rows.shape[0]):
        _draw_block(state, buffer, cursor, rows[k], width)


@njit(cache=True, parallel=True)
def _draw_blocks_parallel(state: np.ndarray, buffer: np.ndarray, cursor: np.ndarray,
                          rows: np.ndarray, width: int) -> None:
    """:func:`_draw_blocks` in parallel threads (each environment's stream is its own, so
    the numbers are the same)."""
    for k in prange(rows.shape[0]):
        _draw_block(state, buffer, cursor, rows[k], width)


def pcg64_words(generator: np.random.Generator) -> np.ndarray | None:
    """``generator``'s PCG64 state as the 4 words :func:`pcg64_next` reads, or None if its
    bit generator is not PCG64."""
    if not isinstance(generator.bit_generator, np.random.PCG64):
        return None
    s = generator.bit_generator.state["state"]
    mask = 2**64 - 1
    return np.array([s["state"] >> 64, s["state"] & mask, s["inc"] >> 64, s["inc"] & mask],
                    dtype=np.uint64)


class NormalStream:
    """Standard-normal rows of fixed ``width`` for ``num`` environments.

    A stream takes its generator over at its first refill after :meth:`seed` (draws made
    from the generator before that, e.g. an initial turbulence state, come first); from
    then on it draws on a copy of the generator's state, and the generator object itself
    no longer advances.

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
        self._state = np.zeros((num, 4), dtype=np.uint64)  # PCG64 words, once taken over
        self._native = np.zeros(num, dtype=np.bool_)  # whether state[i] is the stream's
        self._headroom = 0  # rows every environment still has unread

    def seed(self, index: int, generator: np.random.Generator) -> None:
        """Give environment ``index`` a fresh generator (on its reset)."""
        self._generators[index] = generator
        self._native[index] = False
        self.cursor[index] = self.block
        self._headroom = 0

    def reserve(self, rows: int) -> None:
        """Make sure every environment has ``rows`` unread rows (refilling stale blocks).

        Call once before each kernel call that consumes ``rows`` rows per environment.
        """
        if self.width == 0:
            return
        if self._headroom < rows:
            self._refill(np.flatnonzero(self.cursor > self.block - rows))
            self._headroom = self.block - int(self.cursor.max())
        self._headroom -= rows

    def take(self, index: int) -> np.ndarray:
        """Consume and return one row of environment ``index`` (outside the kernel)."""
        if self.cursor[index] >= self.block:
            self._refill(np.array([index]))
        row = self.buffer[index, self.cursor[index], :self.width].copy()
        self.cursor[index] += 1
        self._headroom = 0
        return row

    def _refill(self, rows: np.ndarray) -> None:
        """Refill the blocks of environments ``rows`` (keeping their unread tails, so the
        stream does not depend on where blocks end)."""
        for i in rows[~self._native[rows]].tolist():
            gen = self._generators[i]
            if gen is None:
                raise RuntimeError("NormalStream: environment was never seeded (reset first)")
            words = pcg64_words(gen)
            if words is None:
                self._refill_numpy(i, gen)
            else:
                self._state[i] = words
                self._native[i] = True
                self._generators[i] = None  # the stream's state has taken over
        native = rows[self._native[rows]]
        draw = _draw_blocks_parallel if len(native) >= PARALLEL_BLOCKS else _draw_blocks
        draw(self._state, self.buffer, self.cursor, native, self.width)

    def _refill_numpy(self, index: int, gen: np.random.Generator) -> None:
        """:meth:`_refill` of one environment by NumPy (a generator other than PCG64)."""
        rows = self.buffer[index, :, :self.width]  # (block, width)
        keep = self.block - int(self.cursor[index])
        if keep:
            rows[:keep] = rows[self.block - keep:].copy()
        gen.standard_normal(out=rows[keep:])
        self.cursor[index] = 0
