"""pendulum_mpc.realaigym.MpcController against a stand-in of RealAIGym's AbstractController."""

import importlib
import importlib.util
import pathlib
import runpy
import sys

import numpy as np
import pytest

import pendulum_mpc as pm
from conftest import DETERMINISTIC, assert_close

STANDIN = str(pathlib.Path(__file__).parent / "standin")
EXAMPLE = pathlib.Path(__file__).parents[1] / "con_pendulum_mpc.py"


def _fresh_realaigym():
    for name in list(sys.modules):
        if name == "pendulum_mpc.realaigym" or name.split(".")[0] == "double_pendulum":
            del sys.modules[name]
    return importlib.import_module("pendulum_mpc.realaigym")


@pytest.fixture
def with_base():
    """pendulum_mpc.realaigym imported with the stand-in double_pendulum on the path."""
    sys.path.insert(0, STANDIN)
    try:
        yield _fresh_realaigym()
    finally:
        sys.path.remove(STANDIN)
        _fresh_realaigym()


def simulator_loop(controller, t_final):
    """RealAIGym's Simulator loop (ideal): measure, get_control_output, step."""
    plant = pm.Plant()
    us = []
    for _ in range(int(round(t_final / 0.002))):
        u = controller.get_control_output(x=plant.state, t=plant.t)
        us.append(np.copy(u))
        plant.step(u)
    return np.array(us)


def test_subclass_of_the_base_when_double_pendulum_is_importable(with_base):
    from double_pendulum.controller.abstract_controller import AbstractController

    rg = with_base
    assert rg.HAS_DOUBLE_PENDULUM
    assert issubclass(rg.MpcController, AbstractController)
    c = rg.MpcController("pendubot")
    assert isinstance(c, AbstractController)
    assert c.u_hist == [[0.0, 0.0]]  # the base's __init__ ran


def test_driven_through_the_base_it_gives_the_rust_torques(with_base):
    c = with_base.MpcController("pendubot", config=DETERMINISTIC)
    c.init()
    us = simulator_loop(c, 2.0)
    rust = pm.simulate("pendubot", t_final=2.0, config=DETERMINISTIC)
    # Preparation right after each output, as the Rust simulator and `serve` do.
    assert_close(us, rust["u_cmd"], 1e-12, "torques")
    assert len(c.x_hist) == len(us) and len(c.u_hist) == len(us) + 1
    assert c.last_status.startswith("Solved")


def test_init_reset_forecast_and_save(with_base, tmp_path):
    # Exact comparisons need a budget that the wall clock cannot bind (one budget covers the
    # whole first call, warm start included).
    c = with_base.MpcController("acrobot", config={"max_solve_time": 1.0})
    assert c.get_forecast() == ([], [], [])
    c.init()
    first = c.get_control_output([0.1, 0.0, 0.0, 0.0], 0.0).tolist()
    T, X, U = c.get_forecast()
    assert T.shape == (21,) and X.shape == (21, 4) and U.shape == (20, 2)
    assert np.all(U[:, 0] == 0.0)  # the acrobot's shoulder is passive
    c.get_control_output([0.5, 0.1, 1.0, 0.0], 0.002)
    c.reset()
    assert c.calls["reset_"] == 1 and c.get_forecast() == ([], [], [])
    assert c.get_control_output([0.1, 0.0, 0.0, 0.0], 0.0).tolist() == first
    c.init()
    assert c.calls["init_"] == 2 and c.x_hist == []
    assert c.get_control_output([0.1, 0.0, 0.0, 0.0], 0.0).tolist() == first
    c.save(str(tmp_path))
    saved = tmp_path / "pendulum_mpc_options.toml"
    assert pm.Controller("acrobot", config=saved).options == c.options
    with pytest.raises(ValueError, match="time t"):
        c.get_control_output([0.0] * 4)
    with pytest.raises(ValueError, match="unknown option `foo`"):
        with_base.MpcController(config={"foo": 1})


def test_preparation_can_be_left_to_the_next_call(with_base):
    c = with_base.MpcController("pendubot", config=DETERMINISTIC, prepare_after_output=False)
    us = simulator_loop(c, 1.0)
    # The runtime then prepares at the start of the next feedback, for the interval measured
    # then rather than the one before: the same iterate up to the rounding of the time stamps.
    rust = pm.simulate("pendubot", t_final=1.0, config=DETERMINISTIC)
    assert_close(us, rust["u_cmd"], 1e-6, "torques")
    assert c.last_status.startswith("Solved")


@pytest.mark.skipif(importlib.util.find_spec("double_pendulum") is not None,
                    reason="the real double_pendulum is installed")
def test_duck_typed_without_double_pendulum():
    rg = _fresh_realaigym()
    assert not rg.HAS_DOUBLE_PENDULUM
    assert rg.MpcController.__mro__[1] is object
    c = rg.MpcController("pendubot")
    c.init_()
    u = c.get_control_output_(np.zeros(4), 0.0)
    assert u.shape == (2,)
    c.reset_()
    assert c.get_forecast() == ([], [], [])


def test_leaderboard_entry(with_base, tmp_path):
    from double_pendulum.controller.abstract_controller import AbstractController

    sim_parameters = tmp_path / "sim_parameters.py"
    sim_parameters.write_text('robot = "acrobot"\n')
    sys.path.insert(0, str(tmp_path))
    try:
        ns = runpy.run_path(str(EXAMPLE))
    finally:
        sys.path.remove(str(tmp_path))
        sys.modules.pop("sim_parameters", None)
    c = ns["controller"]
    assert isinstance(c, AbstractController)
    assert c.controller.robot == "acrobot"
    assert c.calls["init_"] == 1
    cfg = ns["leaderboard_config"]
    assert {"csv_path", "name", "simple_name", "short_description", "readme_path", "username"} <= set(cfg)
    assert c.get_control_output(np.zeros(4), 0.0).shape == (2,)
