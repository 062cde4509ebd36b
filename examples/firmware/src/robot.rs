//! One model type for both robots, so that the controller is compiled once (about half the
//! code of two monomorphised controllers); the dispatch costs a branch per model call.

use generated::{acrobot, pendubot};
use mpc_runtime::{OcpModel, Sensitivity, StateCost, StateQuadratic};

/// The pendubot or the acrobot model, with its parameters.
#[derive(Clone, Copy)]
pub enum Robot {
    /// Shoulder driven.
    Pendubot(pendubot::Model<f32>),
    /// Elbow driven.
    Acrobot(acrobot::Model<f32>),
}

impl OcpModel<f32, 4, 1> for Robot {
    fn continuous(&self, x: &[f32; 4], u: &[f32; 1]) -> [f32; 4] {
        match self {
            Robot::Pendubot(m) => m.continuous(x, u),
            Robot::Acrobot(m) => m.continuous(x, u),
        }
    }

    fn discrete(&self, x: &[f32; 4], u: &[f32; 1], dt: f32) -> [f32; 4] {
        match self {
            Robot::Pendubot(m) => m.discrete(x, u, dt),
            Robot::Acrobot(m) => m.discrete(x, u, dt),
        }
    }

    fn discrete_sensitivity(&self, x: &[f32; 4], u: &[f32; 1], dt: f32) -> Sensitivity<f32, 4, 1> {
        match self {
            Robot::Pendubot(m) => m.discrete_sensitivity(x, u, dt),
            Robot::Acrobot(m) => m.discrete_sensitivity(x, u, dt),
        }
    }

    fn state_cost(
        &self,
        kind: StateCost,
        x: &[f32; 4],
        x_ref: &[f32; 4],
        w: &[f32; 4],
    ) -> StateQuadratic<f32, 4> {
        match self {
            Robot::Pendubot(m) => m.state_cost(kind, x, x_ref, w),
            Robot::Acrobot(m) => m.state_cost(kind, x, x_ref, w),
        }
    }
}
