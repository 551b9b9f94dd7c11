"""The named records of the compiled entry points' argument lists.

Each record's fields are, in order, the parameters of every kernel called with it
(star-unpacked), so a record built by keyword passes each array to the parameter of its
name; and the records the objects build hold those objects' own arrays.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable

import numpy as np
import pytest

from detectors import bank, bank_kernel, decision, ukf
from uasfault_env import simulator
from uasfault_env.actuators import ActuatorParams
from uasfault_env.params import AerosondeParams
from uasfault_env.sensors import SensorSuite
from uasfault_env.wind import WindParams


def parameters(kernel: Callable[..., object]) -> tuple[str, ...]:
    """A compiled kernel's parameter names, from its Python function."""
    return tuple(inspect.signature(kernel.py_func).parameters)  # type: ignore[attr-defined]


@pytest.mark.parametrize(("record", "kernels", "leading", "trailing"), [
    (simulator.StepArgs, (simulator._advance,), (), ()),
    (simulator.StepArgs, (simulator._advance_chunks,), ("chunks",), ()),
    (ukf.DrawArgs, (ukf._draw_serial, ukf._draw_parallel), (), ()),
    (ukf.DrawArgs, (ukf._draw_range,), ("lo", "hi"), ()),
    (ukf.PredictArgs, (ukf._predict_serial, ukf._predict_parallel), (), ()),
    (ukf.PredictArgs, (ukf._predict_range,), ("lo", "hi"), ()),
    (ukf.UpdateArgs, (ukf._update_serial, ukf._update_parallel), (), ()),
    (ukf.UpdateArgs, (ukf._update_range,), ("lo", "hi"), ()),
    (bank.BankKernelState, (bank_kernel.bank_range,), ("lo", "hi", "meas", "inputs"),
     ("steps",)),
    (bank.BankKernelState, (bank_kernel.bank_parallel,), ("lo", "hi", "meas", "inputs"),
     ("steps", "range_at", "range_key")),
])
def test_record_fields_are_the_kernel_parameters(
        record: type, kernels: tuple[Callable[..., object], ...],
        leading: tuple[str, ...], trailing: tuple[str, ...]) -> None:
    for kernel in kernels:
        fields = record._fields  # type: ignore[attr-defined]
        assert parameters(kernel) == leading + fields + trailing


def test_simulator_step_args_are_its_own_arrays() -> None:
    sim = simulator.Simulator(3, AerosondeParams(), ActuatorParams(), SensorSuite.small_uas(),
                              WindParams(turbulence="moderate"), dt=0.01, substeps=2)
    args = sim.step_args
    own = {"x": sim.x, "pos": sim.pos, "healthy": sim.healthy, "cmd": sim.cmd, "t": sim.t,
           "steps": sim.steps, "gain": sim.gain, "max_step": sim.max_step, "lo": sim.lo,
           "hi": sim.hi, "table": sim.table, "fstate": sim.fstate, "kinds": sim.kinds,
           "fault_buf": sim.fault_noise.buffer, "fault_cursor": sim.fault_noise.cursor,
           "turb": sim.turb, "gust": sim.gust, "sigma_w": sim.sigma_w,
           "wind_buf": sim.wind_noise.buffer, "wind_cursor": sim.wind_noise.cursor,
           "wind_ned": sim.wind_ned, "spec": sim.sensing.spec, "suite": sim.sensing.suite,
           "cal": sim.sensing.cal, "delay": sim.sensing.delay,
           "sensor_state": sim.sensing.state,
           "history": sim.sensing.history, "sensor_table": sim.sensing.table,
           "sensor_kinds": sim.sensing.kinds, "latest": sim.sensing.latest,
           "stamp": sim.sensing.stamp,
           "sensor_buf": sim.sensor_noise.buffer, "sensor_cursor": sim.sensor_noise.cursor,
           "meas": sim.meas_sub, "air": sim.air}
    for name, array in own.items():
        assert getattr(args, name) is array, name
    assert args.kp_record.shape == (3,)
    assert (args.dt, args.substeps, args.needs) == (0.01, 2, 3)
    # The kernel is called with the record's values, in its order, as a plain tuple.
    assert type(sim._kernel_args) is tuple
    assert all(a is b for a, b in zip(sim._kernel_args, args, strict=True))


def test_batch_ukf_records_reach_the_parameters_of_their_names() -> None:
    """A record built by keyword fills each parameter of its name: a draw through
    :class:`ukf.DrawArgs` gives the sigma points of the textbook construction."""
    x = np.array([[1.0, -2.0]])
    P = np.array([[[4.0, 1.0], [1.0, 2.0]]])
    scale = 3.0
    out = np.empty((1, 5, 2))
    rep = np.zeros(1, dtype=np.int64)
    assert ukf._draw_serial(*ukf.DrawArgs(x=x, P=P.copy(), scale=scale, out=out, rep=rep,
                                          rel=ukf.REPAIR_REL_FLOOR,
                                          ab=ukf.REPAIR_ABS_FLOOR)) == 0
    L = np.linalg.cholesky(scale * P[0])
    expected = np.vstack([x[0], x[0] + L.T, x[0] - L.T])
    np.testing.assert_allclose(out[0], expected, rtol=1e-14, atol=1e-14)
    assert rep[0] == 0


def test_decision_kernel_args_are_its_own_arrays() -> None:
    """The record :func:`decision.healthy_step` and :func:`decision.decide` take: the
    decision's own arrays (updated in place by the kernels), in the record's order."""
    fd = decision.FaultDecision(2, 0.01)
    own = {"servo": fd._servo, "inputs": fd.inputs, "steps": fd._steps, "const": fd._const,
           "state": fd.state, "flag": fd.flag, "kind": fd.kind, "hist": fd._hist,
           "hist_count": fd._hist_count}
    assert type(fd._kernel_args) is tuple
    record = decision.DecisionKernelState(*fd._kernel_args)
    for name, array in own.items():
        assert getattr(record, name) is array, name
    assert record.dt == 0.01
    # A step through the record moves the decision's own counters.
    fd.healthy(np.zeros((2, 5)))
    fd.step(np.zeros(2), np.zeros((2, 2)), np.full((2, 2), 1e-3))
    np.testing.assert_array_equal(fd._steps, [1, 1])
