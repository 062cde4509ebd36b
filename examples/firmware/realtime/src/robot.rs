//! One model type for all the firmware's controllers, so that the controller is compiled once
//! (about half the code of two monomorphised controllers); the dispatch costs a branch per
//! model call. A board image (feature `robot-pendubot` or `robot-acrobot`) keeps only its
//! robot's hardware model: the match folds away, and so does the other models' code.

#[cfg(not(feature = "robot-pendubot"))]
use generated::acrobot_robot;
#[cfg(not(feature = "robot-acrobot"))]
use generated::pendubot_robot;
#[cfg(not(any(feature = "robot-pendubot", feature = "robot-acrobot")))]
use generated::{acrobot_sim, pendubot_sim};
use mpc_runtime::{CostTerm, OcpModel, Sensitivity, StateQuadratic};

/// A prediction model: the pendubot or the acrobot, ideal (model 1.1) or the robot's (model
/// 1.0 with its smoothed friction), with its parameters.
#[derive(Clone, Copy)]
pub enum Robot {
    /// Shoulder driven, the simulation's model (its zero friction and motor inertia folded).
    #[cfg(not(any(feature = "robot-pendubot", feature = "robot-acrobot")))]
    Pendubot(pendubot_sim::Model<f32>),
    /// Elbow driven, the simulation's model (folded likewise).
    #[cfg(not(any(feature = "robot-pendubot", feature = "robot-acrobot")))]
    Acrobot(acrobot_sim::Model<f32>),
    /// Shoulder driven, the robot's model (friction and motor inertia).
    #[cfg(not(feature = "robot-acrobot"))]
    PendubotHardware(pendubot_robot::Model<f32>),
    /// Elbow driven, the robot's model.
    #[cfg(not(feature = "robot-pendubot"))]
    AcrobotHardware(acrobot_robot::Model<f32>),
}

/// `$body` with `$m` bound to the model inside `$robot`, whichever it is.
macro_rules! with_model {
    ($robot:expr, $m:ident => $body:expr) => {
        match $robot {
            #[cfg(not(any(feature = "robot-pendubot", feature = "robot-acrobot")))]
            Robot::Pendubot($m) => $body,
            #[cfg(not(any(feature = "robot-pendubot", feature = "robot-acrobot")))]
            Robot::Acrobot($m) => $body,
            #[cfg(not(feature = "robot-acrobot"))]
            Robot::PendubotHardware($m) => $body,
            #[cfg(not(feature = "robot-pendubot"))]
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
