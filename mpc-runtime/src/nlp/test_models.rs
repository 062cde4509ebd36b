//! Small models for the solvers' own tests.

use crate::nlp::OcpDefinition;
use crate::problem::{CostTerm, OcpModel, Sensitivity, StateQuadratic};

/// A single pendulum `theta'' = -g sin(theta) + u`, explicit Euler; state `(theta, omega)`.
pub struct Pendulum {
    pub g: f64,
}

impl OcpModel<f64, 2, 1> for Pendulum {
    fn continuous(&self, x: &[f64; 2], u: &[f64; 1]) -> [f64; 2] {
        [x[1], -self.g * x[0].sin() + u[0]]
    }
    fn discrete(&self, x: &[f64; 2], u: &[f64; 1], dt: f64) -> [f64; 2] {
        let f = self.continuous(x, u);
        [x[0] + dt * f[0], x[1] + dt * f[1]]
    }
    fn discrete_sensitivity(&self, x: &[f64; 2], u: &[f64; 1], dt: f64) -> Sensitivity<f64, 2, 1> {
        Sensitivity {
            x_next: self.discrete(x, u, dt),
            a: [[1.0, dt], [-dt * self.g * x[0].cos(), 1.0]],
            b: [[0.0], [dt]],
        }
    }
    fn cost_terms(&self) -> usize {
        1
    }
    fn state_cost(
        &self,
        _term: CostTerm,
        x: &[f64; 2],
        x_ref: &[f64; 2],
        w: &[f64; 2],
    ) -> StateQuadratic<f64, 2> {
        linear_cost(x, x_ref, w)
    }
}

/// A linear model `x+ = A x + B u` (a discretised double integrator) for LQR checks.
pub struct DoubleIntegrator;

impl OcpModel<f64, 2, 1> for DoubleIntegrator {
    fn continuous(&self, x: &[f64; 2], u: &[f64; 1]) -> [f64; 2] {
        [x[1], u[0]]
    }
    fn discrete(&self, x: &[f64; 2], u: &[f64; 1], dt: f64) -> [f64; 2] {
        [x[0] + dt * x[1] + 0.5 * dt * dt * u[0], x[1] + dt * u[0]]
    }
    fn discrete_sensitivity(&self, x: &[f64; 2], u: &[f64; 1], dt: f64) -> Sensitivity<f64, 2, 1> {
        Sensitivity {
            x_next: self.discrete(x, u, dt),
            a: [[1.0, dt], [0.0, 1.0]],
            b: [[0.5 * dt * dt], [dt]],
        }
    }
    fn cost_terms(&self) -> usize {
        1
    }
    fn state_cost(
        &self,
        _term: CostTerm,
        x: &[f64; 2],
        x_ref: &[f64; 2],
        w: &[f64; 2],
    ) -> StateQuadratic<f64, 2> {
        linear_cost(x, x_ref, w)
    }
}

fn linear_cost(x: &[f64; 2], x_ref: &[f64; 2], w: &[f64; 2]) -> StateQuadratic<f64, 2> {
    let r = [x[0] - x_ref[0], x[1] - x_ref[1]];
    StateQuadratic {
        value: 0.5 * (w[0] * r[0] * r[0] + w[1] * r[1] * r[1]),
        grad: [w[0] * r[0], w[1] * r[1]],
        hess: [[w[0], 0.0], [0.0, w[1]]],
    }
}

/// The input bound of [`swing_up`].
pub const UMAX: f64 = 8.0;

/// The [`Pendulum`]'s swing-up to upright over 1.5 s with inputs bounded by [`UMAX`].
pub fn swing_up<const N: usize>() -> OcpDefinition<f64, 2, 1, N> {
    let mut def = OcpDefinition::new(1.5);
    def.set_x_ref(&[core::f64::consts::PI, 0.0]);
    def.q = [1.0, 0.1];
    def.r = [0.05];
    def.q_terminal = [50.0, 5.0];
    def.set_input_bounds([-UMAX], [UMAX]);
    def
}
