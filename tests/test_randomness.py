"""Block-drawn normal streams read as one uninterrupted sequence of their generator."""

from __future__ import annotations

import numpy as np
import pytest

from uasfault_env.randomness import NormalStream


@pytest.mark.parametrize("block", [1, 3, 32])
def test_stream_rows_are_the_generators_normals_in_order(block: int):
    """Rows read by reserve-then-consume (the kernel's way) and by take, mixed, equal the
    generator's own draws row by row, whatever the block size."""
    num, width = 3, 5
    stream = NormalStream(num, width, block)
    for i in range(num):
        stream.seed(i, np.random.default_rng(100 + i))
    rng = np.random.default_rng(7)
    got: list[list[np.ndarray]] = [[] for _ in range(num)]
    for _ in range(40):
        if rng.random() < 0.3:
            i = int(rng.integers(num))
            got[i].append(stream.take(i))
        else:
            rows = int(rng.integers(1, block + 1))
            stream.reserve(rows)
            for i in range(num):  # what the compiled kernel does
                for _ in range(rows):
                    got[i].append(stream.buffer[i, stream.cursor[i], :width].copy())
                    stream.cursor[i] += 1
    for i in range(num):
        want = np.random.default_rng(100 + i).standard_normal((len(got[i]), width))
        np.testing.assert_array_equal(np.array(got[i]), want)


def test_a_stream_of_width_zero_draws_nothing():
    stream = NormalStream(1, 0)
    gen = np.random.default_rng(1)
    stream.seed(0, gen)
    stream.reserve(5)
    assert stream.take(0).shape == (0,)
    assert gen.standard_normal() == np.random.default_rng(1).standard_normal()
