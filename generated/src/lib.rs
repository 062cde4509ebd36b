//! The double-pendulum code emitted by `mpc-codegen` at build time from the model defined
//! through its public API in `models/pendulum.rs`.
//!
//! The modules share one interface (state `x = (q1, q2, dq1, dq2)`, parameters
//! `p = PendulumParams::to_array()`): [`acrobot`] (elbow driven), [`pendubot`] (shoulder driven),
//! their variants for the real robot ([`acrobot_robot`], [`pendubot_robot`]) and for model 1.1
//! with its zero parameters folded ([`acrobot_sim`], [`pendubot_sim`]) or only its zero Coulomb
//! friction ([`acrobot_sim_identified`], [`pendubot_sim_identified`]), and [`two_input`] (both
//! driven, `B = I`). Each has free functions generic over
//! `T: mpc_runtime::Real` (`dynamics`, `dynamics_jacobian`, `mass_matrix`, `rk4`,
//! `rk4_sensitivity`, `energy`, `end_effector`, `state_cost_linear`, `state_cost_embedding`,
//! `state_cost_energy`; the `*_sim` and `*_sim_identified` modules also
//! `rk4_sensitivity_and_state_cost_embedding` and `_energy`, and chain the stage Jacobians in
//! `rk4_sensitivity`), the selectors of those cost terms (`cost_term`, the same in every module:
//! [`cost_term`]), their operation counts (`*_OPS`, `OP_COUNTS`) and a `Model<T>` implementing
//! `mpc_runtime::OcpModel`.
#![no_std]
#![deny(missing_docs)]

use mpc_runtime::Real;

pub use mpc_runtime::OpCount;

/// The acrobot: only the elbow (joint 2) is driven.
pub mod acrobot {
    mpc_runtime::include_model!("acrobot");
}

/// The pendubot: only the shoulder (joint 1) is driven.
pub mod pendubot {
    mpc_runtime::include_model!("pendubot");
}

/// The acrobot for predicting the real robot (model 1.0): the Coulomb friction's slope smoothed
/// so that one RK4 step per shooting interval stays stable near rest.
pub mod acrobot_robot {
    mpc_runtime::include_model!("acrobot_robot");
}

/// The pendubot for predicting the real robot (see [`acrobot_robot`]).
pub mod pendubot_robot {
    mpc_runtime::include_model!("pendubot_robot");
}

/// The acrobot with model 1.1's zero friction and motor inertia folded in at build time (the
/// simulation stage's prediction model): the same functions as [`acrobot`], exact for parameter
/// vectors with those entries zero (`FOLDED_PARAMS`), which they ignore.
pub mod acrobot_sim {
    mpc_runtime::include_model!("acrobot_sim");
}

/// The pendubot with model 1.1's zero friction and motor inertia folded in (see [`acrobot_sim`]).
pub mod pendubot_sim {
    mpc_runtime::include_model!("pendubot_sim");
}

/// The acrobot with only model 1.1's zero Coulomb friction folded in at build time (no `atan`):
/// the prediction model of the online identification (`parameter_estimation`), which changes the
/// inertial parameters, the motor inertia and the damping at run time; exact for parameter
/// vectors with `cf1 = cf2 = 0` (`FOLDED_PARAMS`).
pub mod acrobot_sim_identified {
    mpc_runtime::include_model!("acrobot_sim_identified");
}

/// The pendubot with only model 1.1's zero Coulomb friction folded in (see
/// [`acrobot_sim_identified`]).
pub mod pendubot_sim_identified {
    mpc_runtime::include_model!("pendubot_sim_identified");
}

/// Both joints driven (`B = I`): friction compensation on the passive joint, and the test vectors.
pub mod two_input {
    mpc_runtime::include_model!("two_input");
}

/// Both joints driven for predicting the real robot (the friction of [`acrobot_robot`]): the
/// prediction model of offset-free MPC, which adds an estimated torque on either joint.
pub mod two_input_robot {
    mpc_runtime::include_model!("two_input_robot");
}

/// The selectors of the pendulum's state cost terms `linear`, `embedding` and `energy`
/// (`models/pendulum.rs`), for `OcpDefinition::stage_cost` and `terminal_cost` of any of the
/// modules above: they all define the same terms in the same order (checked at compile time).
pub mod cost_term {
    pub use super::acrobot::cost_term::{EMBEDDING, ENERGY, LINEAR};
}

/// Every module's selectors are those of [`cost_term`].
const _: () = {
    macro_rules! same_terms {
        ($($m:ident),*) => {
            $(
                assert!($m::cost_term::LINEAR.index() == cost_term::LINEAR.index());
                assert!($m::cost_term::EMBEDDING.index() == cost_term::EMBEDDING.index());
                assert!($m::cost_term::ENERGY.index() == cost_term::ENERGY.index());
                assert!($m::COST_TERM_NAMES.len() == acrobot::COST_TERM_NAMES.len());
            )*
        };
    }
    same_terms!(
        pendubot,
        acrobot_robot,
        pendubot_robot,
        acrobot_sim,
        pendubot_sim,
        acrobot_sim_identified,
        pendubot_sim_identified,
        two_input,
        two_input_robot
    );
};

/// The emitted source text of each module (what the snapshot tests compare).
pub mod source {
    /// `acrobot.rs`.
    pub const ACROBOT: &str = include_str!(concat!(env!("OUT_DIR"), "/acrobot.rs"));
    /// `pendubot.rs`.
    pub const PENDUBOT: &str = include_str!(concat!(env!("OUT_DIR"), "/pendubot.rs"));
    /// `acrobot_robot.rs`.
    pub const ACROBOT_ROBOT: &str = include_str!(concat!(env!("OUT_DIR"), "/acrobot_robot.rs"));
    /// `pendubot_robot.rs`.
    pub const PENDUBOT_ROBOT: &str = include_str!(concat!(env!("OUT_DIR"), "/pendubot_robot.rs"));
    /// `acrobot_sim.rs`.
    pub const ACROBOT_SIM: &str = include_str!(concat!(env!("OUT_DIR"), "/acrobot_sim.rs"));
    /// `pendubot_sim.rs`.
    pub const PENDUBOT_SIM: &str = include_str!(concat!(env!("OUT_DIR"), "/pendubot_sim.rs"));
    /// `acrobot_sim_identified.rs`.
    pub const ACROBOT_SIM_IDENTIFIED: &str =
        include_str!(concat!(env!("OUT_DIR"), "/acrobot_sim_identified.rs"));
    /// `pendubot_sim_identified.rs`.
    pub const PENDUBOT_SIM_IDENTIFIED: &str =
        include_str!(concat!(env!("OUT_DIR"), "/pendubot_sim_identified.rs"));
    /// `two_input.rs`.
    pub const TWO_INPUT: &str = include_str!(concat!(env!("OUT_DIR"), "/two_input.rs"));
    /// `two_input_robot.rs`.
    pub const TWO_INPUT_ROBOT: &str = include_str!(concat!(env!("OUT_DIR"), "/two_input_robot.rs"));
}

/// The number of model parameters.
pub const NP: usize = 15;

/// The physical parameters of the double pendulum (`docs/model.md` §6), in `p` order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PendulumParams<T> {
    /// Mass of link 1 (kg).
    pub m1: T,
    /// Mass of link 2 (kg).
    pub m2: T,
    /// Length of link 1 (m).
    pub l1: T,
    /// Length of link 2 (m).
    pub l2: T,
    /// Centre-of-mass distance of link 1 from the shoulder (m).
    pub r1: T,
    /// Centre-of-mass distance of link 2 from the elbow (m).
    pub r2: T,
    /// Inertia of link 1 about the shoulder (kg m^2).
    pub i1: T,
    /// Inertia of link 2 about the elbow (kg m^2).
    pub i2: T,
    /// Viscous damping of the shoulder (N m s).
    pub b1: T,
    /// Viscous damping of the elbow (N m s).
    pub b2: T,
    /// Coulomb friction of the shoulder (N m).
    pub cf1: T,
    /// Coulomb friction of the elbow (N m).
    pub cf2: T,
    /// Motor rotor inertia (kg m^2).
    pub ir: T,
    /// Gear ratio.
    pub gr: T,
    /// Gravity (m/s^2).
    pub g: T,
}

/// Link masses of both models (kg).
pub const MASS: [f64; 2] = [0.5234602302310271, 0.6255677234174437];
/// Link lengths of both models (m).
pub const LENGTH: [f64; 2] = [0.2, 0.3];
/// Centre-of-mass distances of both models (m).
pub const COM: [f64; 2] = [0.2, 0.25569305436052964];
/// Link inertias of both models (kg m^2).
pub const INERTIA: [f64; 2] = [0.031887199591513114, 0.05086984812807257];
/// Viscous damping of model 1.0 (N m s) (model 1.1 has none).
pub const DAMPING_1_0: [f64; 2] = [0.001, 0.001];
/// Coulomb friction of model 1.0 (N m) (model 1.1 has none).
pub const COULOMB_1_0: [f64; 2] = [0.16, 0.12];
/// Motor rotor inertia of model 1.0 (kg m^2) (model 1.1 has none).
pub const ROTOR_INERTIA_1_0: f64 = 6.287203962819607e-05;
/// Gear ratio of both models.
pub const GEAR_RATIO: f64 = 6.0;
/// Gravity (m/s^2).
pub const GRAVITY: f64 = 9.81;
/// Torque limit of the active joint (N m).
pub const TORQUE_LIMIT: f64 = 6.0;

impl<T: Real> PendulumParams<T> {
    /// The parameter vector `p = [m1, m2, l1, l2, r1, r2, I1, I2, b1, b2, cf1, cf2, Ir, gr, g]`.
    pub fn to_array(&self) -> [T; NP] {
        [
            self.m1, self.m2, self.l1, self.l2, self.r1, self.r2, self.i1, self.i2, self.b1,
            self.b2, self.cf1, self.cf2, self.ir, self.gr, self.g,
        ]
    }

    /// The inverse of [`PendulumParams::to_array`].
    pub fn from_array(p: &[T; NP]) -> Self {
        let [m1, m2, l1, l2, r1, r2, i1, i2, b1, b2, cf1, cf2, ir, gr, g] = *p;
        PendulumParams {
            m1,
            m2,
            l1,
            l2,
            r1,
            r2,
            i1,
            i2,
            b1,
            b2,
            cf1,
            cf2,
            ir,
            gr,
            g,
        }
    }

    /// Model 1.1: the competition simulation (no friction, no motor inertia).
    pub fn model_1_1() -> Self {
        let l = T::lit;
        PendulumParams {
            m1: l(MASS[0]),
            m2: l(MASS[1]),
            l1: l(LENGTH[0]),
            l2: l(LENGTH[1]),
            r1: l(COM[0]),
            r2: l(COM[1]),
            i1: l(INERTIA[0]),
            i2: l(INERTIA[1]),
            b1: T::ZERO,
            b2: T::ZERO,
            cf1: T::ZERO,
            cf2: T::ZERO,
            ir: T::ZERO,
            gr: l(GEAR_RATIO),
            g: l(GRAVITY),
        }
    }

    /// Model 1.0: the identified hardware (damping, Coulomb friction, motor inertia).
    pub fn model_1_0() -> Self {
        let l = T::lit;
        PendulumParams {
            b1: l(DAMPING_1_0[0]),
            b2: l(DAMPING_1_0[1]),
            cf1: l(COULOMB_1_0[0]),
            cf2: l(COULOMB_1_0[1]),
            ir: l(ROTOR_INERTIA_1_0),
            ..Self::model_1_1()
        }
    }
}
