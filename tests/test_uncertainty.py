"""Plant uncertainty (:mod:`uasfault_env.uncertainty`) in ``UASFault-v0``.

The oracles: the spreads as the module docstring defines them (each realised parameter
within ``nominal * (1 +/- spread)``, the CG within ``+/- cg * chord``, biases within
``sensor_bias`` noise standard deviations, every other field exactly nominal), the
uniform law they are drawn from (Kolmogorov-Smirnov and correlations), the seeding
contract of the env docstring (a fourth child of ``np.random.default_rng(seed)``), the
trim condition (every dynamic derivative of :func:`uasfault_env.derivatives` below 1e-6 on
the realised airframe), the measurement model ``scale * truth + bias`` with noise off, and
the default env (zero spread flies it bit for bit).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from scipy import stats

import uasfault_env
from uasfault_env import AerosondeParams, PlantUncertainty, RealisedPlant, SensorParams, SensorSuite
from uasfault_env.actuators import ActuatorParams
from uasfault_env.faults import FaultSampler
from uasfault_env.sensors import SENSOR_CHANNELS
from uasfault_env.uncertainty import AERO_FIELDS, CONTROL_FIELDS, MASS_FIELDS, n_draws

NOMINAL = AerosondeParams()
SERVOS = ActuatorParams()
#: Every group at a distinct spread, so that a value drawn with another group's spread shows.
SPREADS = PlantUncertainty(aero=0.2, control=0.15, mass=0.1, cg=0.2, servo=0.3,
                           sensor_scale=0.05, sensor_bias=2.0)
GROUPS = {name: group for group, names in (("aero", AERO_FIELDS), ("control", CONTROL_FIELDS),
                                           ("mass", MASS_FIELDS)) for name in names}


def reset_plant(seed: int, uncertainty: Any = SPREADS, **kwargs: Any) -> dict[str, Any]:
    env = gym.make("UASFault-v0", faults="none", plant_uncertainty=uncertainty, **kwargs)
    _, info = env.reset(seed=seed)
    plant: dict[str, Any] = info["plant"]
    assert env.unwrapped.plant.info()["airframe"] == plant["airframe"]  # type: ignore[attr-defined]
    return plant


def test_from_spread_is_the_documented_mapping() -> None:
    u = PlantUncertainty.from_spread(0.1)
    assert dataclasses.astuple(u) == pytest.approx((0.1, 0.1, 0.1, 0.1, 0.1, 0.01, 1.0, 0.1))
    env = gym.make("UASFault-v0", plant_uncertainty=0.1)
    assert env.unwrapped.plant_uncertainty == u  # type: ignore[attr-defined]
    assert not PlantUncertainty().enabled and PlantUncertainty(cg=0.1).enabled


@pytest.mark.parametrize("value, match", [
    (-0.1, "plant_uncertainty"), (math.nan, "plant_uncertainty"), (1.0, "plant_uncertainty"),
    ("0.1", "plant_uncertainty"), (True, "plant_uncertainty"), ([0.1], "plant_uncertainty"),
    (math.inf, "plant_uncertainty"),
])
def test_bad_plant_uncertainty_raises(value: Any, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        gym.make("UASFault-v0", plant_uncertainty=value)
    with pytest.raises(ValueError, match=match):
        gym.make_vec("UASFault-v0", num_envs=2, plant_uncertainty=value)


@pytest.mark.parametrize("field, value, match", [
    ("aero", -0.01, ">= 0"), ("cg", math.inf, "finite"), ("servo", 1.0, r"\[0, 1\)"),
    ("sensor_scale", 1.5, r"\[0, 1\)"), ("sensor_bias", "1", "number"),
    ("mass", None, "number"), ("control", False, "number"),
])
def test_bad_group_spread_raises_naming_the_field(field: str, value: Any, match: str) -> None:
    with pytest.raises(ValueError, match=f"PlantUncertainty.{field}.*{match}"):
        PlantUncertainty(**{field: value})


def test_mass_spread_that_could_make_the_inertia_singular_is_refused() -> None:
    # jxz = 1 kg m^2: (1 - m) sqrt(jx jz) > (1 + m) jxz holds for m < 0.0927 only.
    airframe = dataclasses.replace(NOMINAL, jxz=1.0)
    limit = (1 - 1 / math.sqrt(0.8244 * 1.759)) / (1 + 1 / math.sqrt(0.8244 * 1.759))
    with pytest.raises(ValueError, match=f"mass.*{limit:.4f}"):
        gym.make("UASFault-v0", airframe=airframe, plant_uncertainty=PlantUncertainty(mass=0.1))
    gym.make("UASFault-v0", airframe=airframe, plant_uncertainty=PlantUncertainty(mass=0.09))


def test_realised_plant_is_within_its_spreads_and_uses_them() -> None:
    ratios: dict[str, list[float]] = {name: [] for name in GROUPS}
    cg_shift: list[tuple[float, float]] = []
    servo: list[np.ndarray] = []
    scale: list[np.ndarray] = []
    bias: list[np.ndarray] = []
    untouched = [f.name for f in dataclasses.fields(NOMINAL)
                 if f.name not in GROUPS and f.name != "cg"]
    tau0, rate0, _, _ = SERVOS.arrays()
    unit = SensorParams().std()
    for seed in range(60):
        plant = reset_plant(seed)
        af = plant["airframe"]
        for name, group in GROUPS.items():
            nominal = getattr(NOMINAL, name)
            value = getattr(af, name)
            if nominal == 0.0:
                assert value == 0.0, name
                continue
            ratio = value / nominal - 1.0
            assert abs(ratio) <= getattr(SPREADS, group), (name, ratio)
            ratios[name].append(ratio / getattr(SPREADS, group))
        for name in untouched:
            assert getattr(af, name) == getattr(NOMINAL, name), name
        dx, dy, dz = np.subtract(af.cg, NOMINAL.cg)
        assert dy == 0.0
        cg_shift.append((dx, dz))
        servo.append(np.concatenate([plant["actuators"]["tau"] / tau0,
                                     plant["actuators"]["rate"] / rate0]) - 1.0)
        scale.append(plant["sensor_scale"] - 1.0)
        bias.append(plant["sensor_bias"] / unit)
    full = {name: max(np.abs(r)) for name, r in ratios.items() if r}
    assert min(full.values()) > 0.8, full  # every parameter reaches near its bound
    bound = SPREADS.cg * NOMINAL.chord
    assert np.abs(cg_shift).max() <= bound and np.abs(cg_shift).max(axis=0).min() > 0.8 * bound
    for draws, spread in ((servo, SPREADS.servo), (scale, SPREADS.sensor_scale),
                          (bias, SPREADS.sensor_bias)):
        a = np.abs(np.array(draws))
        assert a.max() <= spread and a.max(axis=0).min() > 0.8 * spread


def test_draws_are_independent_and_uniform() -> None:
    """Each realised parameter, normalised by its spread, is U(-1, 1), uncorrelated."""
    tau0, rate0, _, _ = SERVOS.arrays()
    unit = SensorParams().std()
    u = []
    for seed in range(500):
        p = SPREADS.draw(np.random.default_rng(seed), NOMINAL, SERVOS, SensorSuite.paper())
        row = [(getattr(p.airframe, n) / getattr(NOMINAL, n) - 1) / getattr(SPREADS, g)
               for n, g in GROUPS.items() if getattr(NOMINAL, n) != 0.0]
        row += list((np.subtract(p.airframe.cg, NOMINAL.cg)[[0, 2]])
                    / (SPREADS.cg * NOMINAL.chord))
        row += list((np.concatenate([np.divide(p.tau, tau0), np.divide(p.rate, rate0)]) - 1)
                    / SPREADS.servo)
        row += list((np.array(p.sensor_scale) - 1) / SPREADS.sensor_scale)
        row += list(np.array(p.sensor_bias) / unit / SPREADS.sensor_bias)
        u.append(row)
    a = np.array(u)
    # cy_p and cy_r are 0, and so are the paper's 7 groups' delays: nothing to spread
    assert a.shape[1] == n_draws(SensorSuite.paper()) - 2 - 7
    for k in range(a.shape[1]):
        assert stats.kstest(a[:, k], stats.uniform(-1, 2).cdf).pvalue > 1e-4, k
    corr = np.corrcoef(a.T)
    off = np.abs(corr[~np.eye(len(corr), dtype=bool)])
    assert off.max() < 0.25  # 500 draws: the standard error of a correlation is 0.045


def test_plant_is_drawn_from_the_fourth_child_of_the_episode_seed() -> None:
    for seed in (0, 7):
        plant = reset_plant(seed)
        expected = SPREADS.draw(np.random.default_rng(seed).spawn(4)[3], NOMINAL, SERVOS,
                                SensorSuite.paper())
        assert plant["airframe"] == expected.airframe
        for key, value in (("sensor_scale", expected.sensor_scale),
                           ("sensor_bias", expected.sensor_bias)):
            assert np.array_equal(plant[key], value)
        assert np.array_equal(plant["actuators"]["tau"], expected.tau)
        assert np.array_equal(plant["actuators"]["rate"], expected.rate)


def test_first_three_children_are_unchanged_by_the_plant_draw() -> None:
    """References and faults come from the same children with and without uncertainty."""
    task = uasfault_env.TaskParams(altitude_spread=10.0, roll_spread=0.1)
    kwargs: dict[str, Any] = {"faults": "random", "task": task,
                              "sampler": FaultSampler(p_nominal=0.0)}
    plain = gym.make("UASFault-v0", **kwargs)
    uncertain = gym.make("UASFault-v0", plant_uncertainty=0.05, **kwargs)
    for seed in range(5):
        _, a = plain.reset(seed=seed)
        _, b = uncertain.reset(seed=seed)
        assert a["scheduled_faults"] == b["scheduled_faults"] and a["scheduled_faults"]
        assert a["references"] == b["references"]


def test_same_seed_same_plant_and_flight_other_seed_other_plant() -> None:
    def flight(seed: int) -> tuple[RealisedPlant, np.ndarray]:
        env = gym.make("UASFault-v0", faults="random", wind="moderate",
                       plant_uncertainty=0.1)
        obs, _ = env.reset(seed=seed)
        rows = [obs]
        for _ in range(200):
            obs, *_ = env.step(obs[15:18])
            rows.append(obs)
        return env.unwrapped.plant, np.array(rows)  # type: ignore[attr-defined]

    (p1, f1), (p2, f2), (p3, f3) = flight(4), flight(4), flight(5)
    assert p1 == p2 and np.array_equal(f1, f2)
    assert p1 != p3 and not np.array_equal(f1, f3)


def test_unseeded_resets_draw_new_plants_reproducibly() -> None:
    plants = []
    for _ in range(2):
        env = gym.make("UASFault-v0", faults="none", plant_uncertainty=0.1)
        env.reset(seed=3)
        plants.append([env.reset()[1]["plant"]["airframe"] for _ in range(3)])
    assert plants[0] == plants[1] and len({repr(p) for p in plants[0]}) == 3


@pytest.mark.parametrize("zero", [0.0, 0, PlantUncertainty(), None])
def test_zero_spread_flies_the_default_env_bit_for_bit(zero: Any) -> None:
    kwargs: dict[str, Any] = {"faults": "random", "wind": "moderate",
                              "sampler": FaultSampler(p_nominal=0.0, onset_range=(0.5, 3.0))}
    default = gym.make("UASFault-v0", **kwargs)
    same = gym.make("UASFault-v0", plant_uncertainty=zero, **kwargs)
    rng = np.random.default_rng(0)
    for seed in (11, None, None):  # seeded, then later resets of the same env
        a, ia = default.reset(seed=seed)
        b, ib = same.reset(seed=seed)
        assert a.tobytes() == b.tobytes() and ia["scheduled_faults"] == ib["scheduled_faults"]
        assert ib["plant"]["airframe"] == AerosondeParams()
        assert (ib["plant"]["sensor_scale"] == 1.0).all()
        assert (ib["plant"]["sensor_bias"] == 0.0).all()
        for _ in range(300):
            act = a[15:18] + 0.1 * rng.uniform(-1, 1, 3)
            a, ra, *_ = default.step(act)
            b, rb, *_ = same.step(act)
            assert a.tobytes() == b.tobytes() and ra == rb


def test_each_episode_starts_trimmed_on_its_realised_plant() -> None:
    """Every dynamic derivative vanishes on the realised airframe (not on the nominal)."""
    airframe_only = PlantUncertainty(aero=0.1, control=0.1, mass=0.1, cg=0.2)
    env = gym.make("UASFault-v0", faults="none", noise=False, plant_uncertainty=airframe_only)
    for seed in range(8):
        _, info = env.reset(seed=seed)
        ts, act = info["true_state"], info["actuators"]
        x = np.array([ts[k] for k in uasfault_env.STATE_NAMES])
        thrust = info["measurement"][11]  # noise off, scale 1, bias 0: the true thrust
        args = (x, act["aileron"], act["elevator"], thrust)
        own = uasfault_env.derivatives(*args, params=info["plant"]["airframe"])
        nominal = uasfault_env.derivatives(*args)
        assert np.abs(own[3:]).max() < 1e-6, (seed, own)
        assert np.abs(nominal[3:]).max() > 1e-3, seed  # the nominal plant is off trim here
        assert act["elevator_cmd"] == act["elevator"]  # the command holds the trim


def test_a_plant_that_cannot_be_trimmed_is_a_clear_error() -> None:
    env = gym.make("UASFault-v0", faults="none", plant_uncertainty=PlantUncertainty(
        control=0.99))
    raised = 0
    for seed in range(40):  # a control power near zero needs more elevator than it has
        try:
            env.reset(seed=seed)
        except ValueError as err:
            assert "plant_uncertainty" in str(err) and "reduce the spreads" in str(err)
            raised += 1
    assert 1 <= raised < 40


def test_sensors_measure_scale_times_truth_plus_bias() -> None:
    env = gym.make("UASFault-v0", faults="none", noise=False,
                   plant_uncertainty=PlantUncertainty(sensor_scale=0.05, sensor_bias=3.0))
    obs, info = env.reset(seed=2)
    scale, bias = info["plant"]["sensor_scale"], info["plant"]["sensor_bias"]
    paper = SensorParams().std()  # noise off: the bias unit is the paper's noise
    assert (np.abs(bias) <= 3.0 * paper).all() and (np.abs(bias) > 0).all()
    for _ in range(50):
        obs, _, _, _, info = env.step(obs[15:18] + 0.05)
    ts = info["true_state"]
    sim = env.unwrapped.sim  # type: ignore[attr-defined]
    truth = [ts["u"], ts["v"], ts["w"], ts["p"], ts["q"], ts["r"], ts["phi"], ts["theta"],
             ts["airspeed"], ts["alpha"], ts["beta"], sim.air[0, 3], -ts["down"]]
    np.testing.assert_allclose(info["measurement_substeps"][-1], scale * truth + bias,
                               rtol=1e-13, atol=1e-13)
    assert len(SENSOR_CHANNELS) == 13


def test_bias_unit_is_the_channels_noise_or_the_papers_when_off() -> None:
    u = PlantUncertainty(sensor_bias=1.0)
    paper = reset_plant(1, u)["sensor_bias"]
    doubled = reset_plant(1, u, sensors=SensorParams(u=0.6, altitude=1.0))["sensor_bias"]
    off = reset_plant(1, u, noise=False)["sensor_bias"]
    assert doubled[0] == pytest.approx(2.0 * paper[0], rel=1e-15)  # the same draw, twice
    assert doubled[12] == pytest.approx(2.0 * paper[12], rel=1e-15)  # the noise
    assert np.array_equal(doubled[1:12], paper[1:12])
    assert np.array_equal(off, paper)


def test_vector_env_plants_are_the_single_envs() -> None:
    envs = gym.make_vec("UASFault-v0", num_envs=3, faults="none", plant_uncertainty=0.1)
    _, info = envs.reset(seed=20)
    assert info["_plant"].all() and info["plant"]["_airframe"].all()
    for i in range(3):
        single = reset_plant(20 + i, 0.1)
        assert info["plant"]["airframe"][i] == single["airframe"]
        assert envs.unwrapped.plants[i].airframe == single["airframe"]  # type: ignore[attr-defined]
        assert np.array_equal(info["plant"]["actuators"]["tau"][i], single["actuators"]["tau"])
        assert np.array_equal(info["plant"]["sensor_bias"][i], single["sensor_bias"])
    _, _, _, _, info = envs.step(np.zeros((3, 3)))
    assert "plant" not in info
