//! One model type for all the firmware's controllers, so that the controller is compiled once
//! (about half the code of two monomorphised controllers); the dispatch costs a branch per
//! model call.

use generated::{acrobot_robot, acrobot_sim, pendubot_robot, pendubot_sim};
use mpc_runtime::{CostTerm, OcpModel, Sensitivity, StateQuadratic};

/// A prediction model: the pendubot or the acrobot, ideal (model 1.1) or the robot's (model
/// 1.0 with its smoothed friction), with its parameters.
#[derive(Clone, Copy)]
pub enum Robot {
    /// Shoulder driven, the simulation's model (its zero friction and motor inertia folded).
    Pendubot(pendubot_sim::Model<f32>),
    /// Elbow driven, the simulation's model (folded likewise).
    Acrobot(acrobot_sim::Model<f32>),
    /// Shoulder driven, the robot's model (friction and motor inertia).
    PendubotHardware(pendubot_robot::Model<f32>),
    /// Elbow driven, the robot's model.
    AcrobotHardware(acrobot_robot::Model<f32>),
}

/// `$body` with `$m` bound to the model inside `$robot`, whichever it is.
macro_rules! with_model {
    ($robot:expr, $m:ident => $body:expr) => {
        match $robot {
            Robot::Pendubot($m) => $body,
            Robot::Acrobot($m) => $body,
            Robot::PendubotHardware($m) => $body,
            Robot::AcrobotHardware($m) => $body,
        }
    };
}

impl OcpModel<f32, 4, 1> for Robot {
    fn continuous(&self, x: &[f32; 4], u: &[f32; 1]) -> [f32; 4] {
        with_model!(self, m => m.continuous(x, u))
    }

    fn discrete(&self, x: &[f32; 4], u: &[f32; 1], dt: f32) -> [f32; 4] {
        with_model!(self, m => m.discrete(x, u, dt))
    }

    fn discrete_sensitivity(&self, x: &[f32; 4], u: &[f32; 1], dt: f32) -> Sensitivity<f32, 4, 1> {
        with_model!(self, m => m.discrete_sensitivity(x, u, dt))
    }

    fn cost_terms(&self) -> usize {
        with_model!(self, m => m.cost_terms())
    }

    fn state_cost(
        &self,
        term: CostTerm,
        x: &[f32; 4],
        x_ref: &[f32; 4],
        w: &[f32; 4],
    ) -> StateQuadratic<f32, 4> {
        with_model!(self, m => m.state_cost(term, x, x_ref, w))
    }
}
