"""pendulum_mpc.Controller against the Rust controller, its options, bad input and a Python-driven
swing-up."""

import json
import math
import subprocess
import threading
import time

import numpy as np
import pytest

import pendulum_mpc as pm
from conftest import DETERMINISTIC, assert_close


def python_loop(robot, t_final, config):
    """Drive the Rust plant from Python: measure, control, prepare, step (what the simulator's
    step does, `after_output` included)."""
    c = pm.Controller(robot=robot, config=config)
    plant = pm.Plant()
    us, xs = [], []
    for _ in range(int(round(t_final / 0.002))):
        x = plant.state
        xs.append(x)
        u = c.control(x, plant.t)
        us.append(u)
        c.prepare()
        plant.step(u)
    return np.array(xs), np.array(us)


@pytest.mark.parametrize("robot,t_final", [("pendubot", 3.0), ("acrobot", 2.0)])
def test_python_loop_gives_the_rust_torques(robot, t_final):
    rust = pm.simulate(robot, t_final=t_final, config=DETERMINISTIC)
    xs, us = python_loop(robot, t_final, DETERMINISTIC)
    assert rust["u_cmd"].shape == us.shape
    assert_close(us, rust["u_cmd"], 1e-12, "torques")
    assert_close(xs, rust["x"], 1e-12, "states")
    # The run is not trivial: it swings up and it uses the torque.
    assert np.max(np.abs(us)) > 1.0
    assert rust["held_from_s"] is not None


def test_simulate_returns_the_trajectory():
    s = pm.simulate("pendubot", x0=[0.1, 0.0, 0.0, 0.0], t_final=1.0)
    n = 500
    assert s["t"].shape == (n,) and s["x"].shape == (n, 4) and s["u_cmd"].shape == (n, 2)
    assert s["x"][0].tolist() == [0.1, 0.0, 0.0, 0.0]
    assert s["max_passive_torque"] == 0.0 and np.all(s["u_cmd"][:, 1] == 0.0)
    assert s["score"] == pytest.approx(s["uptime_s"] / 1.0)
    with pytest.raises(ValueError, match="t_final"):
        pm.simulate("pendubot", t_final=-1.0)
    with pytest.raises(ValueError, match="x0"):
        pm.simulate("pendubot", x0=[0.0, math.nan, 0.0, 0.0])


def test_python_rk4_plant_matches_the_rust_plant(rk4_plant):
    x0 = [0.3, -0.7, 1.1, -2.0]
    ours, theirs = rk4_plant(x0), pm.Plant(x0)
    for k in range(200):
        u = [math.sin(0.05 * k), 2.0 * math.cos(0.03 * k)]
        assert_close(ours.step(u), theirs.step(u), 1e-10, f"state after step {k + 1}")


def test_swing_up_driven_from_python(rk4_plant):
    """The closed loop with a plant written in Python: the pendubot swings up and stays up."""
    c = pm.Controller("pendubot")
    plant = rk4_plant()
    heights, passive = [], 0.0
    for _ in range(2500):  # 5 s
        u = c.control(plant.x, plant.t)
        c.prepare()
        passive = max(passive, abs(u[1]))
        plant.step(u)
        heights.append(plant.ee_height())
    up = 0.9 * (rk4_plant.L1 + rk4_plant.L2)
    assert passive == 0.0
    assert min(heights[-1000:]) > up, f"not held up over the last 2 s: min height {min(heights[-1000:]):.3f} m"
    assert c.last_status.startswith("Solved"), c.last_status


def test_option_errors_name_the_option(tmp_path):
    with pytest.raises(ValueError, match="unknown option `horizon`"):
        pm.Controller(config={"horizon": 3})
    with pytest.raises(ValueError, match="`prediction_horizon`"):
        pm.Controller(config={"prediction_horizon": -1.0})
    with pytest.raises(ValueError, match="invalid MPC config"):
        pm.Controller(config={"q": [1.0, 2.0]})
    with pytest.raises(ValueError, match="invalid MPC config"):
        pm.Controller(config={"wrap_angle": "yes"})
    with pytest.raises(TypeError, match="`q`"):
        pm.Controller(config={"q": [1.0, object(), 1.0, 1.0]})
    with pytest.raises(ValueError, match='invalid robot "cart"'):
        pm.Controller(robot="cart")
    with pytest.raises(ValueError, match='invalid preset "best"'):
        pm.Controller(preset="best")
    with pytest.raises(ValueError, match='invalid solver "ipopt"'):
        pm.Controller(solver="ipopt")
    with pytest.raises(FileNotFoundError, match="cannot read config file"):
        pm.Controller(config=str(tmp_path / "missing.toml"))
    with pytest.raises(TypeError, match="config must be"):
        pm.Controller(config=3)
    bad = tmp_path / "bad.toml"
    bad.write_text("prediction_horizon = 0.0\n")
    with pytest.raises(ValueError, match="`prediction_horizon`"):
        pm.Controller(config=bad)


def test_option_errors_are_the_cli_messages(tmp_path, cli):
    for text in ["horizon = 3\n", "prediction_horizon = -1.0\n", "q = [1.0, 2.0]\n"]:
        f = tmp_path / "c.toml"
        f.write_text(text)
        r = subprocess.run([cli, "--robot", "pendubot", "--config", str(f), "swingup"],
                           capture_output=True, text=True)
        assert r.returncode != 0
        with pytest.raises(ValueError) as e:
            pm.Controller("pendubot", config=f)
        assert r.stderr.strip() == f"error: {e.value}".strip()


def test_config_overlays_the_preset_and_options_round_trip(tmp_path):
    base = pm.Controller("acrobot")
    c = pm.Controller("acrobot", config={"wrap_angle": True, "mpc_cycle_dt": 0.004,
                                         "q": np.array([1.0, 2.0, 0.1, 0.1])})
    o = c.options
    assert o["wrap_angle"] is True and o["mpc_cycle_dt"] == 0.004 and o["q"] == [1.0, 2.0, 0.1, 0.1]
    assert o["r"] == base.options["r"]
    assert pm.Controller("acrobot", config=o).options == o
    f = tmp_path / "o.toml"
    f.write_text(c.options_toml)
    assert pm.Controller("acrobot", config=f).options == o
    assert pm.Controller("pendubot", solver="ddp").options["solver_type"] == "ddp"
    assert pm.Controller("pendubot", preset="seed").options != pm.Controller("pendubot").options


@pytest.mark.parametrize("x", [
    [0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [],
    [math.nan, 0.0, 0.0, 0.0],
    [0.0, 0.0, math.inf, 0.0],
    np.full(4, np.nan),
])
def test_bad_input_gives_the_runtime_status_and_zero_torque(x):
    c = pm.Controller("pendubot")
    u = c.control([0.0, 0.0, 0.0, 0.0], 0.0)
    assert c.last_status == "Solved(Success)"
    u = c.control(x, 0.002)
    assert isinstance(u, np.ndarray) and u.shape == (2,) and u.dtype == np.float64
    assert u.tolist() == [0.0, 0.0]
    assert c.last_status == "InvalidMeasurement"
    # It recovers with the next good measurement.
    c.control([0.0, 0.0, 0.0, 0.0], 0.004)
    assert c.last_status.startswith("Solved"), c.last_status


def test_non_finite_time_and_wrong_types():
    c = pm.Controller("pendubot")
    assert c.control([0.0] * 4, math.nan).tolist() == [0.0, 0.0]
    assert c.last_status == "InvalidMeasurement"
    with pytest.raises(TypeError, match="x must be"):
        c.control("abcd", 0.0)
    with pytest.raises(TypeError):
        c.control([0.0] * 4, "now")
    # Integer arrays and tuples are measurements too.
    assert c.control(np.zeros(4, dtype=np.int64), 0.0).shape == (2,)
    assert c.last_status.startswith("Solved")
    assert c.control((0, 0, 0, 0), 0.002).shape == (2,)


def test_prediction_stats_and_reset():
    # Without delay compensation the prediction starts at the measurement itself (the tuned
    # pendubot's own 5 ms of it start the prediction that far ahead: checked at the end).
    # Undamped, so that the first call's QPs meet the torque bounds and the stats count
    # active-set iterations (the preset's damped steps stay inside them here: 0 iterations).
    c = pm.Controller("pendubot", config={"delay_compensation": 0.0, "levenberg_marquardt": 0.0})
    assert c.prediction() is None and c.stats is None
    x = [0.2, 0.0, 0.0, 0.0]
    u0 = c.control(x, 0.5)
    p = c.prediction()
    assert p["t"].shape == (21,) and p["x"].shape == (21, 4) and p["u"].shape == (20, 2)
    assert p["t"][0] == 0.5 and p["t"][-1] == pytest.approx(0.5 + c.options["prediction_horizon"])
    assert np.all(np.diff(p["t"]) > 0)
    assert_close(p["x"][0], x, 1e-9, "first predicted state")
    assert np.all(p["u"][:, 1] == 0.0)  # the pendubot's elbow is passive
    assert p["u"][0, 0] == pytest.approx(u0[0])
    s = c.stats
    assert s["outcome"] == "solved" and s["qp_iterations"] >= 1 and s["nlp_iterations"] >= 1
    assert s["feedback_us"] > 0 and s["prepare_us"] is None
    assert c.qp_iterations == s["qp_iterations"]
    c.prepare()
    assert c.stats["prepare_us"] > 0
    assert c.last_call_us > 0
    c.reset()
    assert c.prediction() is None and c.stats is None
    # A reset controller is a fresh one (with a budget the wall clock cannot bind: one budget
    # covers the whole first call, warm start included).
    unbound = {"max_solve_time": 1.0}
    c = pm.Controller("pendubot", config=unbound)
    first = c.control(x, 0.5).tolist()
    c.control([0.3, 0.1, 1.0, 0.0], 0.502)
    c.reset()
    assert c.control(x, 0.5).tolist() == first
    assert first == pm.Controller("pendubot", config=unbound).control(x, 0.5).tolist()
    assert "SQP-RTI" in c.settings and c.robot == "pendubot" and "pendubot" in repr(c)
    # The preset's delay compensation: the solver starts from the measurement predicted 5 ms
    # ahead, which gravity has moved (the velocities most), not from the measurement.
    ahead = pm.Controller("pendubot")
    assert ahead.options["delay_compensation"] == pytest.approx(0.005)
    ahead.control(x, 0.5)
    x0 = np.asarray(ahead.prediction()["x"][0])
    assert abs(x0[0] - x[0]) < 0.01 and np.max(np.abs(x0 - np.asarray(x))) > 1e-3


def test_compete_returns_the_cli_data(cli, tmp_path):
    # With the default 10 ms budget a solve cut short by a busy machine changes the run, so
    # compare with a budget that is never reached.
    f = tmp_path / "c.toml"
    f.write_text("max_solve_time = 1.0\n")
    got = pm.compete("pendubot", [0, 1], config=DETERMINISTIC)
    r = subprocess.run([cli, "--robot", "pendubot", "--config", str(f), "--json", "compete",
                        "--seeds", "0,1"], capture_output=True, text=True, check=True)
    want = json.loads(r.stdout.strip().splitlines()[-1])
    assert got == want


def test_compete_and_its_arguments():
    r = pm.compete("pendubot", 3, config={"mpc_cycle_dt": 0.004})
    assert r["robot"] == "pendubot" and r["seeds"] == [3] and len(r["scores"]) == 1
    assert r["score"] == r["scores"][0] and 0.0 <= r["score"] <= 1.0
    assert "every 4 ms" in r["controller"]
    assert r["max_passive_torque"] == 0.0
    with pytest.raises(ValueError, match='invalid stage "robot"'):
        pm.compete("pendubot", 0, stage="robot")
    with pytest.raises(ValueError, match="seeds"):
        pm.compete("pendubot", [])
    with pytest.raises(ValueError, match="seeds"):
        pm.compete("pendubot", [-1])
    with pytest.raises(ValueError, match="unknown option `foo`"):
        pm.compete("pendubot", 0, config={"foo": 1})


def test_robustness_returns_the_cli_data(cli, tmp_path):
    f = tmp_path / "c.toml"
    f.write_text("max_solve_time = 1.0\n")
    got = pm.robustness("pendubot", criteria=["delay"], quick=True, seed=2, config=DETERMINISTIC)
    r = subprocess.run([cli, "--robot", "pendubot", "--config", str(f), "--json", "robustness",
                        "--criteria", "delay", "--quick", "--seed", "2"],
                       capture_output=True, text=True, check=True)
    want = json.loads(r.stdout.strip().splitlines()[-1])
    assert got == want


def test_robustness_and_its_arguments():
    r = pm.robustness("both", criteria="delay", quick=True)
    assert r["robot"] == "both" and [x["robot"] for x in r["results"]] == ["acrobot", "pendubot"]
    d = r["results"][1]["criteria"]["delay"]
    assert len(d["levels"]) == 5 and len(d["passed"]) == 5 and 0.0 <= d["score"] <= 1.0
    with pytest.raises(ValueError, match='invalid criterion "wind"'):
        pm.robustness("pendubot", criteria=["wind"])


def test_long_calls_release_the_gil():
    """While compete runs in a thread, the main thread keeps running Python."""
    done = threading.Event()
    thread = threading.Thread(target=lambda: (pm.compete("pendubot", [0, 1]), done.set()))
    thread.start()
    gaps, last = [], time.perf_counter()
    while not done.is_set():
        time.sleep(0.001)
        now = time.perf_counter()
        gaps.append(now - last)
        last = now
    thread.join()
    assert len(gaps) > 50, f"only {len(gaps)} main-thread ticks during compete"
    assert max(gaps) < 0.2, f"the main thread stalled for {max(gaps):.3f} s"
