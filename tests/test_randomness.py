"""Block-drawn normal streams read as one uninterrupted sequence of their generator."""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest

import uasfault_env  # noqa: F401  (registers the env)
from uasfault_env.randomness import PARALLEL_BLOCKS, NormalStream, pcg64_words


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


@pytest.mark.parametrize("num", [3, PARALLEL_BLOCKS + 5])  # serial and parallel drawing
def test_compiled_draws_are_numpys_bit_for_bit(num: int):
    """The compiled PCG64 + ziggurat gives NumPy's own normals (150,000 on each stream
    checked, so the ziggurat's rare tail and wedge branches are taken many times), for
    generators seeded as the environments seed theirs (spawned children)."""
    width, block, blocks = 1000, 50, 3
    stream = NormalStream(num, width, block)
    children = np.random.default_rng(2026).spawn(num)
    for i, child in enumerate(children):
        stream.seed(i, child)
    got = []
    for _ in range(blocks):
        stream.reserve(block)
        got.append(stream.buffer[:, :, :width].copy())
        stream.cursor[:] = block  # consumed
    want_children = np.random.default_rng(2026).spawn(num)
    for i in (0, num // 2, num - 1):
        want = want_children[i].standard_normal((blocks * block, width))
        np.testing.assert_array_equal(np.concatenate([g[i] for g in got]), want)


def test_a_stream_takes_its_generator_over_at_its_first_refill():
    """Draws made from the generator between seed and the first refill (the initial
    turbulence state) come before the stream's."""
    stream = NormalStream(1, 4)
    gen = np.random.default_rng(11)
    stream.seed(0, gen)
    first = gen.standard_normal(3)
    rows = np.array([stream.take(0) for _ in range(5)])
    want = np.random.default_rng(11).standard_normal(3 + 20)
    np.testing.assert_array_equal(first, want[:3])
    np.testing.assert_array_equal(rows.ravel(), want[3:])


def test_a_generator_on_another_bit_generator_is_drawn_by_numpy():
    stream = NormalStream(1, 3, block=4)
    stream.seed(0, np.random.Generator(np.random.MT19937(5)))
    rows = np.array([stream.take(0) for _ in range(10)])
    want = np.random.Generator(np.random.MT19937(5)).standard_normal((10, 3))
    np.testing.assert_array_equal(rows, want)


def test_pcg64_words_are_the_generators_state():
    gen = np.random.default_rng(3)
    words = pcg64_words(gen)
    assert words is not None
    s = gen.bit_generator.state["state"]
    assert (int(words[0]) << 64) | int(words[1]) == s["state"]
    assert (int(words[2]) << 64) | int(words[3]) == s["inc"]
    assert pcg64_words(np.random.Generator(np.random.MT19937(1))) is None


def test_an_unseeded_stream_says_so():
    for width in (0, 3):
        with pytest.raises(RuntimeError, match="never seeded"):
            NormalStream(1, width).take(0)


def test_advance_reserved_refuses_to_read_past_the_streams() -> None:
    """Simulator.advance_reserved without the rows reserved raises (the kernel would read
    past the noise buffers); with them reserved it flies as Simulator.step does."""
    env = gym.make("UASFault-v0", faults="random", wind="moderate", substeps=2)
    env.reset(seed=4)
    sim = env.unwrapped.sim  # type: ignore[attr-defined]
    twin = copy.deepcopy(sim)
    with pytest.raises(RuntimeError, match=r"call fault_noise\.reserve\(2\) first"):
        sim.advance_reserved()
    for stream in (sim.fault_noise, sim.wind_noise, sim.sensor_noise):
        stream.reserve(2)
    sim.advance_reserved()
    twin.step()
    np.testing.assert_array_equal(sim.x, twin.x)
    np.testing.assert_array_equal(sim.meas_sub, twin.meas_sub)
