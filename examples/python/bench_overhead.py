"""Per-call overhead of pendulum_mpc.Controller.control from Python, against the `serve` pipe.

Both ways get the same measurements (a recorded closed-loop pendubot run), so the Rust work per
call is the same, and the overhead of a call is its time seen from Python minus the time of the
Rust call itself (`Controller.last_call_us`, measured inside Rust with the GIL released):

- in process: `c.control(x, t)` timed with time.perf_counter_ns, then `c.prepare()` (not timed),
  once with 1 ms of other Python work (a busy wait) between calls, as in a 2 ms control loop,
  and once back to back (warm caches: the binding's own cost);
- pipe: `pendulum-mpc serve --robot pendubot`, one line written and one answer read, timed;
  between calls the same 1 ms busy wait, in which serve's preparation (after its answer) is done.

    python examples/python/bench_overhead.py [--steps 3000] [--bin target/release/pendulum-mpc]

Without --bin (or $PENDULUM_MPC_BIN) it uses target/release/pendulum-mpc, else `cargo run --release`.
"""

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np

import pendulum_mpc as pm

ROOT = pathlib.Path(__file__).resolve().parents[2]
# Deterministic solves (no time budget reached), so that both ways compute the same torques.
CONFIG = {"max_solve_time": 1.0}


def stats(v):
    v = np.asarray(v, dtype=float)
    return {"median": float(np.median(v)), "p99": float(np.percentile(v, 99)),
            "max": float(np.max(v))}


def fmt(s):
    return f"median {s['median']:8.2f}   p99 {s['p99']:8.2f}   max {s['max']:9.2f}"


def spin(seconds):
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


def serve_command(args, config_path):
    tail = ["serve", "--robot", "pendubot", "--config", config_path]
    binary = args.bin or os.environ.get("PENDULUM_MPC_BIN")
    if binary is None and (ROOT / "target" / "release" / "pendulum-mpc").exists():
        binary = str(ROOT / "target" / "release" / "pendulum-mpc")
    if binary is not None:
        return [binary] + tail
    return ["cargo", "run", "--quiet", "--release", "-p", "examples", "--"] + tail


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000, help="calls per way (2 ms each)")
    ap.add_argument("--bin", help="the pendulum-mpc binary")
    args = ap.parse_args()
    n = args.steps

    run = pm.simulate("pendubot", t_final=n * 0.002, config=CONFIG)
    xs = [np.ascontiguousarray(x) for x in run["x_meas"][:n]]
    ts = [float(t) for t in run["t"][:n]]

    # The cost of the timer itself, to be read against the overhead.
    timer = []
    for _ in range(n):
        a = time.perf_counter_ns()
        b = time.perf_counter_ns()
        timer.append((b - a) * 1e-3)

    def in_process(other_work):
        c = pm.Controller("pendubot", config=CONFIG)
        py_us, rust_us, u_py = [], [], []
        for x, t in zip(xs, ts):
            a = time.perf_counter_ns()
            u = c.control(x, t)
            b = time.perf_counter_ns()
            py_us.append((b - a) * 1e-3)
            rust_us.append(c.last_call_us)
            u_py.append(u)
            c.prepare()
            if other_work:
                spin(0.001)
        return np.array(py_us), np.array(rust_us), u_py

    # Back to back (only the preparation between calls: warm caches), then with 1 ms of other
    # Python work between calls, as in a control loop and as the pipe is timed.
    py_b2b, rust_b2b, _ = in_process(False)
    py_us, rust_us, u_py = in_process(True)
    overhead_b2b = py_b2b - rust_b2b
    overhead = py_us - rust_us

    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as f:
        f.write("".join(f"{k} = {v}\n" for k, v in CONFIG.items()))
        config_path = f.name
    cmd = serve_command(args, config_path)
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL, text=True, bufsize=1)
    pipe_us, u_pipe = [], []
    try:
        # One untimed line so that a `cargo run` build and the process start are not counted;
        # then `reset` so that the timed run starts from a fresh controller.
        proc.stdin.write("0 0 0 0 0\n")
        proc.stdin.flush()
        proc.stdout.readline()
        proc.stdin.write("reset\n")
        proc.stdin.flush()
        for x, t in zip(xs, ts):
            line = " ".join(repr(float(v)) for v in (t, *x)) + "\n"
            a = time.perf_counter_ns()
            proc.stdin.write(line)
            proc.stdin.flush()
            answer = proc.stdout.readline()
            b = time.perf_counter_ns()
            pipe_us.append((b - a) * 1e-3)
            u_pipe.append([float(v) for v in answer.split()])
            spin(0.001)
    finally:
        proc.stdin.close()
        proc.wait(timeout=30)
        os.unlink(config_path)
    pipe_overhead = np.array(pipe_us) - np.array(rust_us)
    deviation = float(np.max(np.abs(np.array(u_py) - np.array(u_pipe))))

    res = {
        "calls": n,
        "timer_us": stats(timer),
        "rust_control_us": stats(rust_us),
        "python_control_us": stats(py_us),
        "python_overhead_us": stats(overhead),
        "python_overhead_back_to_back_us": stats(overhead_b2b),
        "pipe_round_trip_us": stats(pipe_us),
        "pipe_overhead_us": stats(pipe_overhead),
        "max_torque_difference": deviation,
    }
    print(f"pendubot, tuned preset (SQP-RTI), {n} calls on a recorded closed-loop run; "
          f"Python {sys.version.split()[0]}, serve: {' '.join(cmd[:1])}")
    print(f"  Rust control call              [us]  {fmt(res['rust_control_us'])}")
    print(f"  Controller.control from Python [us]  {fmt(res['python_control_us'])}")
    print(f"  overhead of the Python call    [us]  {fmt(res['python_overhead_us'])}")
    print(f"    same, calls back to back     [us]  {fmt(res['python_overhead_back_to_back_us'])}")
    print(f"  serve pipe round trip          [us]  {fmt(res['pipe_round_trip_us'])}")
    print(f"  overhead of the pipe           [us]  {fmt(res['pipe_overhead_us'])}")
    print(f"  (perf_counter_ns pair alone    [us]  {fmt(res['timer_us'])})")
    ratio = res["pipe_overhead_us"]["median"] / max(res["python_overhead_us"]["median"], 1e-9)
    print(f"  median overhead: in process {res['python_overhead_us']['median']:.2f} us, "
          f"pipe {res['pipe_overhead_us']['median']:.2f} us ({ratio:.0f}x); "
          f"largest torque difference between the two {deviation:.1e}")
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
