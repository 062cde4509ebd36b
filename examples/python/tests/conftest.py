"""Shared helpers of the pendulum_mpc tests."""

import math
import os
import pathlib
import shutil

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]

# A generous time budget: the controller's default (10 ms) could cut a solve short on a loaded
# machine, and then two runs of the same loop would differ. The comparisons need determinism.
DETERMINISTIC = {"max_solve_time": 1.0}


def cli_binary():
    """The command-line tool, if built: $PENDULUM_MPC_BIN, target/release, or on PATH."""
    env = os.environ.get("PENDULUM_MPC_BIN")
    if env:
        return env
    built = ROOT / "target" / "release" / "pendulum-mpc"
    if built.exists():
        return str(built)
    return shutil.which("pendulum-mpc")


@pytest.fixture
def cli():
    """Path of the CLI; the test is skipped (with the reason) when it is not built."""
    path = cli_binary()
    if path is None:
        pytest.skip("pendulum-mpc binary not built (cargo build --release -p examples)")
    return path


class Rk4Plant:
    """The double pendulum of model 1.1 (README 'Model'; examples/src/model.rs), written out
    independently here: M(q) ddq + C(q, dq) dq = G(q) + tau, RK4 at dt, no friction."""

    M1, M2 = 0.5234602302310271, 0.6255677234174437
    L1, L2 = 0.2, 0.3
    R1, R2 = 0.2, 0.25569305436052964
    I1, I2 = 0.031887199591513114, 0.05086984812807257
    G = 9.81

    def __init__(self, x0=(0.0, 0.0, 0.0, 0.0), dt=0.002):
        self.x = list(map(float, x0))
        self.dt = dt
        self.t = 0.0
        self.steps = 0

    def xdot(self, x, tau):
        q1, q2, dq1, dq2 = x
        c2, s2 = math.cos(q2), math.sin(q2)
        m11 = self.I1 + self.I2 + self.M2 * self.L1**2 + 2 * self.M2 * self.L1 * self.R2 * c2
        m12 = self.I2 + self.M2 * self.L1 * self.R2 * c2
        m22 = self.I2
        h = self.M2 * self.L1 * self.R2 * s2
        # Coriolis and centrifugal terms C(q, dq) dq.
        c1 = -2 * h * dq2 * dq1 - h * dq2 * dq2
        cc2 = h * dq1 * dq1
        s12 = math.sin(q1 + q2)
        g1 = -self.M1 * self.G * self.R1 * math.sin(q1) - self.M2 * self.G * (
            self.L1 * math.sin(q1) + self.R2 * s12
        )
        g2 = -self.M2 * self.G * self.R2 * s12
        b1 = tau[0] - c1 + g1
        b2 = tau[1] - cc2 + g2
        det = m11 * m22 - m12 * m12
        return [dq1, dq2, (m22 * b1 - m12 * b2) / det, (-m12 * b1 + m11 * b2) / det]

    def step(self, tau, limit=6.0):
        tau = [min(max(float(u), -limit), limit) for u in tau]
        x, dt = self.x, self.dt
        k1 = self.xdot(x, tau)
        k2 = self.xdot([a + 0.5 * dt * k for a, k in zip(x, k1)], tau)
        k3 = self.xdot([a + 0.5 * dt * k for a, k in zip(x, k2)], tau)
        k4 = self.xdot([a + dt * k for a, k in zip(x, k3)], tau)
        self.x = [a + dt * (p + 2 * (q + r) + s) / 6 for a, p, q, r, s in zip(x, k1, k2, k3, k4)]
        self.steps += 1
        self.t = self.steps * dt
        return self.x

    def ee_height(self):
        q1, q2 = self.x[0], self.x[1]
        return -self.L1 * math.cos(q1) - self.L2 * math.cos(q1 + q2)


@pytest.fixture
def rk4_plant():
    return Rk4Plant


def assert_close(a, b, tol, what):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, f"{what}: shapes {a.shape} vs {b.shape}"
    err = float(np.max(np.abs(a - b))) if a.size else 0.0
    assert err <= tol, f"{what}: max deviation {err:.3e} > {tol:.0e}"
