//! The swing-up and stabilisation controller of the seed paper (Burchard and Stark, "Real-Time
//! Model Predictive Control for the Swing-Up Problem of an Underactuated Double Pendulum"), with
//! every option of its "Controller Options" table, typed.
//!
//! The state is `x = (q1, q2, dq1, dq2)` (RealAIGym's convention: hanging down is `0`, upright is
//! `(pi, 0, 0, 0)`); the output is a torque for each of the two joints.

use crate::estimator::{covariance_defect, Ekf, EkfSettings, InputBuffer};
use crate::nlp::ddp::{DdpSettings, DdpSolver};
use crate::nlp::sqp::{SqpSettings, SqpSolver};
use crate::nlp::{cost, Clock, Deadline, NlpStatus, OcpDefinition, Trajectory};
use crate::problem::{OcpModel, StateCost, JOINTS};
use crate::qp::{
    CondensingActiveSet, IpmMode, OcpQp, OcpQpSolution, OcpQpSolver, QpSettings, QpStatus,
    RiccatiIpm,
};
use crate::real::Real;

/// Number of states of the double pendulum.
pub const NX: usize = 4;

/// The NLP algorithm (the seed's `solver_type`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum SolverType {
    /// Full SQP to convergence at every control step.
    Sqp,
    /// One SQP iteration per control step, split into preparation and feedback.
    #[default]
    SqpRti,
    /// Differential dynamic programming to convergence at every control step.
    Ddp,
}

/// What the solver is given as the current state (`estimator`, `docs/estimator.md`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Estimator {
    /// The measurement as it comes (the seed's behaviour).
    #[default]
    None,
    /// An extended Kalman filter on the prediction model, fed the measurement and the applied
    /// input at every call (`docs/estimator.md` §3).
    Ekf,
}

/// Which joint the model's first input drives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Actuation {
    /// Acrobot: the elbow (joint 2) is actuated.
    Elbow,
    /// Pendubot: the shoulder (joint 1) is actuated.
    Shoulder,
}

impl Actuation {
    /// Index of the active joint.
    pub fn active_joint(self) -> usize {
        match self {
            Actuation::Shoulder => 0,
            Actuation::Elbow => 1,
        }
    }
}

/// The QP solver behind the SQP (the seed's `qp_solver`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum QpSolverKind {
    /// Full condensing and a dense active-set solver (the fast path for one input).
    #[default]
    FullCondensingActiveSet,
    /// Partial condensing with this block size and a Riccati interior-point solver (the seed's
    /// `PARTIAL_CONDENSING_HPIPM`).
    PartialCondensingIpm {
        /// Stages per condensed block (1: no condensing).
        block_size: usize,
    },
}

/// Every option of the controller. Field names follow the seed's table.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(
        deny_unknown_fields,
        bound(
            serialize = "T: serde::Serialize",
            deserialize = "T: serde::Deserialize<'de> + Copy + Default"
        )
    )
)]
pub struct ControllerOptions<T, const NU: usize, const N: usize> {
    /// Which joint the single input drives (for two-input models: the joint limited by
    /// `torque_limit`; the other one gets the friction-compensation bound).
    pub actuation: Actuation,
    /// Prediction horizon in seconds (`prediction_horizon`); `N` shooting nodes are a
    /// generation-time constant.
    pub prediction_horizon: T,
    /// Maximum number of NLP iterations of SQP and DDP solves (`Nlp_max_iter`).
    pub nlp_max_iter: u32,
    /// Time budget of one solve in seconds (`max_solve_time`).
    pub max_solve_time: T,
    /// NLP algorithm (`solver_type`).
    pub solver_type: SolverType,
    /// Angles enter the cost through `(sin q, cos q)`, invariant to `2 pi` shifts, and measured
    /// angles are taken modulo `2 pi` (`wrap_angle`).
    pub wrap_angle: bool,
    /// Measured angles are taken within `pi` of the target, with the linear cost too (implied
    /// by `wrap_angle`): the cost then never asks for extra turns.
    pub wrap_measurement: bool,
    /// Window `|q_i| <= angle_limit` (rad) that the raw, unwrapped joint angles must keep to (the
    /// real robot's limit checks). When finite, measurements are taken raw and each solve aims
    /// at the upright target (`x_target` plus whole turns) nearest the measured angle among
    /// those at least half a turn inside the window, so the controller never winds up.
    /// Infinite: no window.
    pub angle_limit: T,
    /// Before the first control (and after every jump in time) run full SQP iterations from the
    /// measured state to get a good initial guess (`warm_start`).
    pub warm_start: bool,
    /// Per-node scaling of the stage cost (`scaling`).
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_array"))]
    pub scaling: [T; N],
    /// Interval lengths grow linearly with the node index (`nonuniform_grid`).
    pub nonuniform_grid: bool,
    /// The terminal cost is the distance of the total energy to the upright energy, weighted by
    /// `q_final[0]`, instead of the state distance (`use_energy_for_terminal_cost`).
    pub use_energy_for_terminal_cost: bool,
    /// On a failed solve keep the last good solution, apply its next input and shift it
    /// (`fallback_on_solver_fail`).
    pub fallback_on_solver_fail: bool,
    /// Allow a torque on the passive joint for friction compensation (two-input models only).
    /// Breaks the competition rule that the passive joint gets exactly zero.
    pub friction_compensation: bool,
    /// Bound of that torque in N m (`friction_compensation_on_inactive_joint`).
    pub friction_compensation_on_inactive_joint: T,
    /// Weight in `[0, 1)` of the last solution's predicted velocities against the measured
    /// ones (0: measurements as they come), a model-based filter against velocity noise.
    pub velocity_filter: T,
    /// Time between solves in seconds; the torque is held in between (`mpc_cycle_dt`).
    pub mpc_cycle_dt: T,
    /// A PID on the active joint tracks the predicted state instead of applying the optimal
    /// input directly (`pd_tracking`).
    pub pd_tracking: bool,
    /// Time step of that PID in seconds (`outer_cycle_dt`).
    pub outer_cycle_dt: T,
    /// Proportional gain of the PID (`pd_KP`).
    pub pd_kp: T,
    /// Derivative gain of the PID (`pd_KD`).
    pub pd_kd: T,
    /// Integral gain of the PID (`pd_KI`).
    pub pd_ki: T,
    /// Levenberg-Marquardt regularisation added to the Hessian diagonals (acados'
    /// `levenberg_marquardt`).
    pub levenberg_marquardt: T,
    /// QP solver (`qp_solver`).
    pub qp_solver: QpSolverKind,
    /// QP tolerance (`qp_solver_tolerance`).
    pub qp_solver_tolerance: T,
    /// Interior-point mode (`hpipm_mode`).
    pub hpipm_mode: IpmMode,
    /// Bound on both joint speeds on the path nodes, rad/s.
    pub velocity_max: T,
    /// Bound on both joint speeds on the terminal node, rad/s.
    pub velocity_max_final: T,
    /// Make the velocity bounds soft (L1 + L2 slack penalties) so that a fast handover state
    /// cannot make the QP infeasible.
    pub soft_velocity_bounds: bool,
    /// L1 penalty of the velocity-bound slacks.
    pub soft_penalty_linear: T,
    /// L2 penalty of the velocity-bound slacks.
    pub soft_penalty_quadratic: T,
    /// Torque limit of the active joint, N m.
    pub torque_limit: T,
    /// Stage state weights, diagonal of `Q` (`1/2 r' Q r`).
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_array"))]
    pub q: [T; NX],
    /// Input weights, diagonal of `R`.
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_array"))]
    pub r: [T; NU],
    /// Terminal state weights, diagonal of `Q_f`.
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_array"))]
    pub q_final: [T; NX],
    /// Target state.
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_array"))]
    pub x_target: [T; NX],
    /// Age of the measurement when it reaches the controller plus the loop's own latency, s
    /// (`delay_compensation`, 0: none): before each solve the state is predicted forward over
    /// it through the prediction model with the inputs applied meanwhile
    /// (`docs/estimator.md` §2).
    pub delay_compensation: T,
    /// What the solver sees as the current state (`estimator`).
    pub estimator: Estimator,
    /// The estimator also estimates a constant disturbance torque per joint, which the
    /// prediction model adds (offset-free MPC, `docs/estimator.md` §3). Needs `estimator = ekf`
    /// and a prediction model that takes joint torques.
    pub disturbance_estimation: bool,
    /// Covariance of the EKF's process noise per second, state order (symmetric positive
    /// definite).
    pub process_noise: [[T; NX]; NX],
    /// Covariance of the EKF's measurement noise, state order (symmetric positive definite).
    pub measurement_noise: [[T; NX]; NX],
    /// Covariance of the disturbances' random walk per second, (N m)^2 / s (symmetric positive
    /// definite).
    pub disturbance_noise: [[T; JOINTS]; JOINTS],
}

/// The allowed range of a numeric option: from `min` to `max`, each end included or not.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    /// Lower end.
    pub min: f64,
    /// Upper end.
    pub max: f64,
    /// Whether `min` itself is allowed.
    pub min_included: bool,
    /// Whether `max` itself is allowed.
    pub max_included: bool,
    /// Where the bound comes from, for the error message (empty: nothing to say).
    pub why: &'static str,
}

impl Range {
    /// `[min, max]`.
    pub const fn closed(min: f64, max: f64) -> Self {
        Range {
            min,
            max,
            min_included: true,
            max_included: true,
            why: "",
        }
    }

    /// `(min, max]`.
    pub const fn above(min: f64, max: f64) -> Self {
        Range {
            min_included: false,
            ..Range::closed(min, max)
        }
    }

    /// `[min, max)`.
    pub const fn below(min: f64, max: f64) -> Self {
        Range {
            max_included: false,
            ..Range::closed(min, max)
        }
    }

    /// The same range, with the source of its bound for the error message.
    pub const fn because(self, why: &'static str) -> Self {
        Range { why, ..self }
    }

    /// Whether `v` is in the range (never for NaN).
    pub fn contains(&self, v: f64) -> bool {
        let above_min = if self.min_included {
            v >= self.min
        } else {
            v > self.min
        };
        let below_max = if self.max_included {
            v <= self.max
        } else {
            v < self.max
        };
        above_min && below_max
    }
}

/// A number in an error message: plain when of moderate size, in scientific notation when very
/// large or very small (a plain `1e-300` has 300 digits).
struct Num(f64);

impl core::fmt::Display for Num {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        // Plain notation from this magnitude up to `PLAIN_MAX`.
        const PLAIN_MIN: f64 = 1e-4;
        const PLAIN_MAX: f64 = 1e6;
        let a = self.0.abs();
        if a == 0.0 || !a.is_finite() || (PLAIN_MIN..PLAIN_MAX).contains(&a) {
            write!(f, "{}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}

impl core::fmt::Display for Range {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let open = if self.min_included { '[' } else { '(' };
        let close = if self.max_included { ']' } else { ')' };
        write!(f, "{open}{}, {}{close}", Num(self.min), Num(self.max))?;
        if !self.why.is_empty() {
            write!(f, " ({})", self.why)?;
        }
        Ok(())
    }
}

/// The allowed ranges of the numeric options, with where each number comes from.
pub mod limits {
    use super::Range;

    /// The motor's torque limit of RealAIGym's double pendulum, N m (`docs/model.md` §4; the
    /// same number as `generated::TORQUE_LIMIT`).
    pub const MOTOR_TORQUE_LIMIT: f64 = 6.0;
    /// The torque the rules allow on the passive joint "for friction compensation", N m
    /// (`docs/protocols.md` §5, the real-system stage: a declared bend of the rules).
    pub const PASSIVE_FRICTION_ALLOWANCE: f64 = 0.5;
    /// Largest weight, penalty or regularisation: beyond it the cost's condition number (against
    /// the smallest input weights of `1e-6`) exceeds what f64 resolves.
    pub const MAX_WEIGHT: f64 = 1e12;
    /// Largest velocity bound and target coordinate (rad, rad/s): over three times the
    /// hardware's 30 rad/s; a bound beyond it bounds nothing.
    pub const MAX_STATE: f64 = 100.0;
    /// Longest prediction horizon, s: many times the pendulum's swing-up time.
    pub const MAX_PREDICTION_HORIZON: f64 = 10.0;
    /// Shortest prediction horizon, s: the `N` intervals of a shorter one are shorter than a
    /// hundredth of the 2 ms simulator step, and predict nothing.
    pub const MIN_PREDICTION_HORIZON: f64 = 1e-3;
    /// Longest time between solves (and PID steps), s: 500 simulator steps of 2 ms.
    pub const MAX_CYCLE_DT: f64 = 1.0;
    /// Longest time budget of one solve, s: no real-time controller waits longer.
    pub const MAX_SOLVE_TIME: f64 = 10.0;
    /// Most NLP iterations of one solve (the seed's default is 500).
    pub const MAX_NLP_ITER: f64 = 100_000.0;
    /// Largest PID gain (N m / rad and the like): the torque is clipped far below its effect.
    pub const MAX_GAIN: f64 = 1e6;
    /// Loosest QP tolerance: a tolerance of 1 accepts any iterate.
    pub const MAX_QP_TOLERANCE: f64 = 1.0;

    /// `prediction_horizon`, s.
    pub const PREDICTION_HORIZON: Range =
        Range::closed(MIN_PREDICTION_HORIZON, MAX_PREDICTION_HORIZON);
    /// `nlp_max_iter`.
    pub const NLP_MAX_ITER: Range = Range::closed(1.0, MAX_NLP_ITER);
    /// `max_solve_time`, s: any positive budget is a budget.
    pub const MAX_SOLVE_TIME_RANGE: Range = Range::above(0.0, MAX_SOLVE_TIME);
    /// Weights, penalties and regularisation.
    pub const WEIGHT: Range = Range::closed(0.0, MAX_WEIGHT);
    /// `friction_compensation_on_inactive_joint`, N m.
    pub const FRICTION_COMPENSATION: Range = Range::closed(0.0, PASSIVE_FRICTION_ALLOWANCE)
        .because("0.5 N m: what the rules allow on the passive joint for friction compensation");
    /// `torque_limit`, N m.
    pub const TORQUE_LIMIT: Range =
        Range::above(0.0, MOTOR_TORQUE_LIMIT).because("6 N m: the motor's torque limit");
    /// `mpc_cycle_dt`, s (0: a solve at every call).
    pub const MPC_CYCLE_DT: Range = Range::closed(0.0, MAX_CYCLE_DT);
    /// `outer_cycle_dt`, s.
    pub const OUTER_CYCLE_DT: Range = Range::above(0.0, MAX_CYCLE_DT);
    /// `velocity_filter`: a weight below 1 (1 would ignore the measurements).
    pub const VELOCITY_FILTER: Range = Range::below(0.0, 1.0);
    /// `pd_kp`, `pd_kd`, `pd_ki`.
    pub const GAIN: Range = Range::closed(0.0, MAX_GAIN);
    /// `qp_solver_tolerance`.
    pub const QP_SOLVER_TOLERANCE: Range = Range::above(0.0, MAX_QP_TOLERANCE);
    /// `velocity_max`, `velocity_max_final`, rad/s.
    pub const VELOCITY_MAX: Range = Range::above(0.0, MAX_STATE);
    /// Each coordinate of `x_target` (rad, rad/s).
    pub const X_TARGET: Range = Range::closed(-MAX_STATE, MAX_STATE);
    /// `angle_limit`, rad: more than half a turn, so that a target fits; infinite: no window.
    pub const ANGLE_LIMIT: Range =
        Range::above(core::f64::consts::PI, f64::INFINITY).because("infinite: no window");
    /// Longest `delay_compensation`, s: the input buffer's 128 calls at 1 kHz, with margin
    /// (`docs/estimator.md` §2); more than twice the robustness benchmark's 40 ms.
    pub const MAX_DELAY_COMPENSATION: f64 = 0.1;
    /// `delay_compensation`, s.
    pub const DELAY_COMPENSATION: Range = Range::closed(0.0, MAX_DELAY_COMPENSATION)
        .because("0.1 s: what the input buffer covers at 1 kHz");
    /// A covariance's asymmetry `a[i][j] - a[j][i]`: none allowed.
    pub const COVARIANCE_SYMMETRY: Range =
        Range::closed(0.0, 0.0).because("a covariance must be symmetric");
    /// The pivots of a covariance's Cholesky factorisation.
    pub const COVARIANCE_PIVOT: Range = Range::above(0.0, f64::INFINITY)
        .because("a pivot of its Cholesky factorisation: a covariance must be positive definite");
}

/// An option that failed validation, named as in [`ControllerOptions`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum OptionError {
    /// The named option is not valid with the others (for example friction compensation on a
    /// one-input model).
    Invalid(&'static str),
    /// The named option's value (or one element of it) is outside its allowed range.
    OutOfRange {
        /// The option.
        option: &'static str,
        /// The offending value.
        value: f64,
        /// The allowed range.
        range: Range,
    },
}

impl core::fmt::Display for OptionError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            OptionError::Invalid(name) => write!(f, "invalid controller option `{name}`"),
            OptionError::OutOfRange {
                option,
                value,
                range,
            } => write!(
                f,
                "controller option `{option}` = {} is outside its allowed range {range}",
                Num(*value)
            ),
        }
    }
}

/// Seed values used by the presets (`docs/seed-controller.md` §4 and §5).
mod seed {
    /// Prediction horizon, s.
    pub const PREDICTION_HORIZON: f64 = 0.5;
    /// Hardware velocity limit, rad/s.
    pub const VELOCITY_MAX: f64 = 30.0;
    /// Torque limit, N m: the motor's.
    pub const TORQUE_LIMIT: f64 = super::limits::MOTOR_TORQUE_LIMIT;
    /// Stage weights `diag(100, 100, 10, 10)`.
    pub const Q: [f64; 4] = [100.0, 100.0, 10.0, 10.0];
    /// Terminal weights `diag(1e4, 1e4, 100, 100)`.
    pub const Q_FINAL: [f64; 4] = [1e4, 1e4, 100.0, 100.0];
    /// Input weight of the acrobot submission.
    pub const R_ACROBOT: f64 = 1e-6;
    /// Input weight of the pendubot submission.
    pub const R_PENDUBOT: f64 = 1e-5;
    /// `Nlp_max_iter` of the submission.
    pub const NLP_MAX_ITER: u32 = 40;
    /// `max_solve_time` of the submission, s.
    pub const MAX_SOLVE_TIME: f64 = 0.01;
    /// One solve every 2.5 ms in the submission.
    pub const MPC_CYCLE_DT: f64 = 0.0025;
    /// `qp_solver_tolerance` of the submission.
    pub const QP_TOLERANCE: f64 = 1e-3;
    /// Default passive-joint friction compensation, N m: what the rules allow.
    pub const FRICTION_COMPENSATION: f64 = super::limits::PASSIVE_FRICTION_ALLOWANCE;
    /// Default `outer_cycle_dt`, s.
    pub const OUTER_CYCLE_DT: f64 = 0.001;
}

/// The estimator's default noise model (`docs/estimator.md` §4).
mod noise {
    /// Measurement noise variances: angles to about a milliradian (encoders), velocities with
    /// the 0.2 rad/s sigma of the EKF test and the middle of the robustness sweep.
    pub const MEASUREMENT: [f64; 4] = [1e-6, 1e-6, 0.04, 0.04];
    /// Process noise variances per second: small on the angles (they integrate the
    /// velocities), larger on the velocities (the model's acceleration errors).
    pub const PROCESS: [f64; 4] = [1e-6, 1e-6, 0.1, 0.1];
    /// Disturbance random-walk variance per second, (N m)^2 / s.
    pub const DISTURBANCE: [f64; 2] = [0.1, 0.1];

    /// The diagonal matrix of `v`.
    pub fn diagonal<T: crate::real::Real, const K: usize>(v: [f64; K]) -> [[T; K]; K] {
        let mut m = [[T::ZERO; K]; K];
        for i in 0..K {
            m[i][i] = T::lit(v[i]);
        }
        m
    }
}

/// Our tuning, measured on the competition and recovery benchmarks.
mod tuned {
    /// One solve per RealAIGym simulator step of 2 ms (500 Hz).
    pub const MPC_CYCLE_DT: f64 = 0.002;
    /// Acrobot prediction horizon, s.
    pub const ACROBOT_HORIZON: f64 = 0.9;
    /// Stage weights: the seed's angle weights, velocity weights a tenth.
    pub const Q: [f64; 4] = [100.0, 100.0, 1.0, 1.0];
    /// Pendubot terminal weights.
    pub const PENDUBOT_Q_FINAL: [f64; 4] = [1e5, 1e5, 1e3, 1e3];
    /// The EKF (`docs/estimator.md`), also in the hardware presets: on the robustness
    /// benchmark's velocity noise (quick grid, pendubot) 40 % -> 100 %, with competition scores
    /// (seeds 0-9) of 0.7465 (pendubot, against 0.744) and 0.737 (acrobot, against 0.735), and
    /// on the real-system stage with the hardware preset 0.7345 (against 0.733) and 0.681
    /// (against 0.680), measured with the default noise model. Disturbance estimation stays off:
    /// it lowered the quick grid's model inaccuracy (README, "Robustness"). Delay compensation:
    /// see [`PENDUBOT_DELAY_COMPENSATION`].
    pub const ESTIMATOR: super::Estimator = super::Estimator::Ekf;
    /// The EKF's process noise variances per second in the tuned presets (`docs/estimator.md`
    /// §4): the velocities' 10 (rad/s)^2 / s, a hundred times the default, so that the filter
    /// follows the plant's accelerations where the model is wrong. Measured with
    /// [`MEASUREMENT_NOISE`] against the defaults (robustness, seed 0, quick grid, model /
    /// velocity noise / delay): pendubot 0.68 / 1.0 / 0.4 -> 0.74 / 1.0 / 0.6, acrobot
    /// 0.68 / 0.8 / 0.6 -> 0.72 / 1.0 / 0.6; competition (seeds 0-9) pendubot 0.7445 -> 0.7448,
    /// acrobot 0.7355 -> 0.7369, real-system stage acrobot 0.6780 -> 0.6815.
    pub const PROCESS_NOISE: [f64; 4] = [1e-6, 1e-6, 10.0, 10.0];
    /// The EKF's measurement noise variances in the tuned presets: velocities with a sigma of
    /// 1 rad/s (twice the robustness sweep's largest), so that the velocity comes mostly from the
    /// precise angles' change and the noisy measured velocity weighs little (see
    /// [`PROCESS_NOISE`]).
    pub const MEASUREMENT_NOISE: [f64; 4] = [1e-6, 1e-6, 1.0, 1.0];
    /// The pendubot's `delay_compensation`, s: with the noise model above, on the robustness
    /// benchmark (seed 0, full grid) 0.884 -> 0.960 overall (time delay 57.1 % -> 100 %, model
    /// inaccuracy 78.1 % -> 80.5 %; with 20 ms 0.944), and its competition score (seeds 0-9)
    /// 0.7448 -> 0.7484 (20 ms: 0.7451). The acrobot's competition score fell to 0.6834 with
    /// 20 ms (0.7369 without), so the acrobot has none.
    pub const PENDUBOT_DELAY_COMPENSATION: f64 = 0.025;
}

/// The real robot's limits as the hardware presets keep to them (`docs/protocols.md` §5).
mod hardware {
    /// The raw-angle limit check of the real-system stage, rad.
    pub const ANGLE_LIMIT: f64 = 3.5 * core::f64::consts::PI;
    /// Soft bound on both joint speeds: the seed's hardware bound, 4 rad/s below the stage's
    /// 20 rad/s check.
    pub const VELOCITY_MAX: f64 = 16.0;
    /// Time budget of a control call, s: three quarters of the 2 ms cycle of a 500 Hz loop, the
    /// rest left for the measurement, the bus and the margin of the deadline.
    pub const MAX_SOLVE_TIME: f64 = 0.0015;
    /// SQP iterations per call: on the real-system stage 4 scored as 8 and 40 did (acrobot
    /// 0.672, 0.670, 0.667; pendubot 0.724, 0.726 with 4 and 8, seeds 0-3), at a tenth of the
    /// work; SQP-RTI scored 0.522 and 0.709.
    pub const NLP_MAX_ITER: u32 = 4;
}

impl<T: Real, const NU: usize, const N: usize> ControllerOptions<T, NU, N> {
    /// The defaults of the seed's options table, for the given actuation.
    pub fn defaults(actuation: Actuation) -> Self {
        let lit = T::lit;
        Self {
            actuation,
            prediction_horizon: lit(seed::PREDICTION_HORIZON),
            nlp_max_iter: 500,
            max_solve_time: T::ONE,
            solver_type: SolverType::SqpRti,
            wrap_angle: false,
            wrap_measurement: false,
            angle_limit: T::INFINITY,
            warm_start: true,
            scaling: [T::ONE; N],
            nonuniform_grid: false,
            use_energy_for_terminal_cost: false,
            fallback_on_solver_fail: false,
            friction_compensation: false,
            friction_compensation_on_inactive_joint: lit(seed::FRICTION_COMPENSATION),
            velocity_filter: T::ZERO,
            mpc_cycle_dt: lit(0.01),
            pd_tracking: false,
            outer_cycle_dt: lit(seed::OUTER_CYCLE_DT),
            pd_kp: T::ZERO,
            pd_kd: T::ZERO,
            pd_ki: T::ZERO,
            levenberg_marquardt: T::ZERO,
            qp_solver: QpSolverKind::FullCondensingActiveSet,
            qp_solver_tolerance: lit(1e-8),
            hpipm_mode: IpmMode::Robust,
            velocity_max: lit(seed::VELOCITY_MAX),
            velocity_max_final: lit(seed::VELOCITY_MAX),
            soft_velocity_bounds: true,
            soft_penalty_linear: lit(1e3),
            soft_penalty_quadratic: lit(1e3),
            torque_limit: lit(seed::TORQUE_LIMIT),
            q: seed::Q.map(lit),
            r: [lit(seed::R_PENDUBOT); NU],
            q_final: seed::Q_FINAL.map(lit),
            x_target: [lit(core::f64::consts::PI), T::ZERO, T::ZERO, T::ZERO],
            delay_compensation: T::ZERO,
            estimator: Estimator::None,
            disturbance_estimation: false,
            process_noise: noise::diagonal(noise::PROCESS),
            measurement_noise: noise::diagonal(noise::MEASUREMENT),
            disturbance_noise: noise::diagonal(noise::DISTURBANCE),
        }
    }

    /// The seed's submitted acrobot controller (`docs/seed-controller.md` §5).
    pub fn acrobot() -> Self {
        let mut o = Self::submission(Actuation::Elbow);
        o.r = [T::lit(seed::R_ACROBOT); NU];
        o
    }

    /// The seed's submitted pendubot controller (`docs/seed-controller.md` §5).
    pub fn pendubot() -> Self {
        let mut o = Self::submission(Actuation::Shoulder);
        o.r = [T::lit(seed::R_PENDUBOT); NU];
        o
    }

    /// Our acrobot tuning: full SQP (one RTI iteration per step recovers too slowly after a
    /// reset: competition score 0.62 against 0.73) with a solve every simulator step (500 Hz), a
    /// longer horizon, which the elbow needs to swing the arm up from rest (with 0.5 s it stalls
    /// hanging down), lighter velocity weights, measured angles taken near the target, and the
    /// EKF (see [`tuned::ESTIMATOR`]).
    pub fn tuned_acrobot() -> Self {
        let mut o = Self::acrobot();
        o.tuned_estimator();
        o.mpc_cycle_dt = T::lit(tuned::MPC_CYCLE_DT);
        o.prediction_horizon = T::lit(tuned::ACROBOT_HORIZON);
        o.solver_type = SolverType::Sqp;
        o.wrap_measurement = true;
        o.q = tuned::Q.map(T::lit);
        o
    }

    /// Our pendubot tuning: the submission with a solve every simulator step (500 Hz), lighter
    /// velocity weights, a heavier terminal cost, measured angles taken near the target, the EKF
    /// (see [`tuned::ESTIMATOR`]) and 25 ms of delay compensation
    /// (`tuned::PENDUBOT_DELAY_COMPENSATION`).
    pub fn tuned_pendubot() -> Self {
        let mut o = Self::pendubot();
        o.tuned_estimator();
        o.mpc_cycle_dt = T::lit(tuned::MPC_CYCLE_DT);
        o.wrap_measurement = true;
        o.q = tuned::Q.map(T::lit);
        o.q_final = tuned::PENDUBOT_Q_FINAL.map(T::lit);
        o.delay_compensation = T::lit(tuned::PENDUBOT_DELAY_COMPENSATION);
        o
    }

    /// What we would run on the real robot (`docs/protocols.md` §5), for the acrobot: the tuned
    /// acrobot with the robot's limits kept with margin (raw angles inside the `3.5 pi` window,
    /// soft speed bounds below the 20 rad/s check), in bounded time (SQP of at most
    /// `hardware::NLP_MAX_ITER` iterations within a 1.5 ms budget). The host predicts with
    /// model 1.0.
    pub fn hardware_acrobot() -> Self {
        Self::hardware(Self::tuned_acrobot())
    }

    /// What we would run on the real robot, for the pendubot (see
    /// [`hardware_acrobot`](Self::hardware_acrobot)).
    pub fn hardware_pendubot() -> Self {
        let mut o = Self::hardware(Self::tuned_pendubot());
        // The default noise model: with the tuned presets' the real-system stage scored 0.7340
        // against 0.7362 (seeds 0-9). No delay compensation: the stage's simulation has no
        // delay, and it was not measured there.
        o.process_noise = noise::diagonal(noise::PROCESS);
        o.measurement_noise = noise::diagonal(noise::MEASUREMENT);
        o.delay_compensation = T::ZERO;
        o
    }

    /// The tuned presets' estimator and its noise model ([`tuned::ESTIMATOR`],
    /// [`tuned::PROCESS_NOISE`], [`tuned::MEASUREMENT_NOISE`]).
    fn tuned_estimator(&mut self) {
        self.estimator = tuned::ESTIMATOR;
        self.process_noise = noise::diagonal(tuned::PROCESS_NOISE);
        self.measurement_noise = noise::diagonal(tuned::MEASUREMENT_NOISE);
    }

    fn hardware(mut o: Self) -> Self {
        o.angle_limit = T::lit(hardware::ANGLE_LIMIT);
        o.velocity_max = T::lit(hardware::VELOCITY_MAX);
        o.velocity_max_final = T::lit(hardware::VELOCITY_MAX);
        o.soft_velocity_bounds = true;
        o.max_solve_time = T::lit(hardware::MAX_SOLVE_TIME);
        o.solver_type = SolverType::Sqp;
        o.nlp_max_iter = hardware::NLP_MAX_ITER;
        o
    }

    fn submission(actuation: Actuation) -> Self {
        let mut o = Self::defaults(actuation);
        o.nlp_max_iter = seed::NLP_MAX_ITER;
        o.max_solve_time = T::lit(seed::MAX_SOLVE_TIME);
        o.fallback_on_solver_fail = true;
        o.mpc_cycle_dt = T::lit(seed::MPC_CYCLE_DT);
        o.qp_solver_tolerance = T::lit(seed::QP_TOLERANCE);
        o
    }

    /// Checks every option; the error names the first invalid one, its value and the allowed
    /// range ([`limits`]).
    pub fn validate(&self) -> Result<(), OptionError> {
        use limits::*;
        let check_all = |option: &'static str, values: &[T], range: Range| match values
            .iter()
            .find(|v| !range.contains(v.to_f64()))
        {
            None => Ok(()),
            Some(v) => Err(OptionError::OutOfRange {
                option,
                value: v.to_f64(),
                range,
            }),
        };
        let check =
            |option: &'static str, value: T, range: Range| check_all(option, &[value], range);
        check(
            "prediction_horizon",
            self.prediction_horizon,
            PREDICTION_HORIZON,
        )?;
        check(
            "nlp_max_iter",
            T::lit(f64::from(self.nlp_max_iter)),
            NLP_MAX_ITER,
        )?;
        check("max_solve_time", self.max_solve_time, MAX_SOLVE_TIME_RANGE)?;
        check("angle_limit", self.angle_limit, ANGLE_LIMIT)?;
        check_all("scaling", &self.scaling, WEIGHT)?;
        check(
            "friction_compensation_on_inactive_joint",
            self.friction_compensation_on_inactive_joint,
            FRICTION_COMPENSATION,
        )?;
        if self.friction_compensation && NU != 2 {
            return Err(OptionError::Invalid("friction_compensation"));
        }
        check("mpc_cycle_dt", self.mpc_cycle_dt, MPC_CYCLE_DT)?;
        check("velocity_filter", self.velocity_filter, VELOCITY_FILTER)?;
        check("outer_cycle_dt", self.outer_cycle_dt, OUTER_CYCLE_DT)?;
        check("pd_kp", self.pd_kp, GAIN)?;
        check("pd_kd", self.pd_kd, GAIN)?;
        check("pd_ki", self.pd_ki, GAIN)?;
        check("levenberg_marquardt", self.levenberg_marquardt, WEIGHT)?;
        if let QpSolverKind::PartialCondensingIpm { block_size } = self.qp_solver {
            if !(1..=N).contains(&block_size) {
                return Err(OptionError::OutOfRange {
                    option: "qp_solver",
                    value: block_size as f64,
                    range: Range::closed(1.0, N as f64)
                        .because("a block spans 1 to N shooting intervals"),
                });
            }
        }
        check(
            "qp_solver_tolerance",
            self.qp_solver_tolerance,
            QP_SOLVER_TOLERANCE,
        )?;
        check("velocity_max", self.velocity_max, VELOCITY_MAX)?;
        check("velocity_max_final", self.velocity_max_final, VELOCITY_MAX)?;
        check("soft_penalty_linear", self.soft_penalty_linear, WEIGHT)?;
        check(
            "soft_penalty_quadratic",
            self.soft_penalty_quadratic,
            WEIGHT,
        )?;
        check("torque_limit", self.torque_limit, TORQUE_LIMIT)?;
        check_all("q", &self.q, WEIGHT)?;
        check_all("r", &self.r, WEIGHT)?;
        check_all("q_final", &self.q_final, WEIGHT)?;
        check_all("x_target", &self.x_target, X_TARGET)?;
        check(
            "delay_compensation",
            self.delay_compensation,
            DELAY_COMPENSATION,
        )?;
        check_covariance("process_noise", &self.process_noise)?;
        check_covariance("measurement_noise", &self.measurement_noise)?;
        check_covariance("disturbance_noise", &self.disturbance_noise)?;
        if self.disturbance_estimation && self.estimator != Estimator::Ekf {
            return Err(OptionError::Invalid("disturbance_estimation"));
        }
        Ok(())
    }

    /// The filter's noise model.
    pub fn ekf_settings(&self) -> EkfSettings<T> {
        EkfSettings {
            process_noise: self.process_noise,
            measurement_noise: self.measurement_noise,
            disturbance_noise: self.disturbance_noise,
            disturbance: self.disturbance_estimation,
        }
    }

    /// The shooting-interval lengths: uniform, or growing linearly with the node index
    /// (`dt_n` proportional to `n + 1`) and summing to the horizon.
    pub fn grid(&self) -> [T; N] {
        let mut dt = [self.prediction_horizon / T::lit(N as f64); N];
        if self.nonuniform_grid {
            let total = T::lit((N * (N + 1) / 2) as f64);
            for (n, d) in dt.iter_mut().enumerate() {
                *d = self.prediction_horizon * T::lit((n + 1) as f64) / total;
            }
        }
        dt
    }

    /// The NLP these options describe.
    pub fn ocp(&self) -> OcpDefinition<T, NX, NU, N> {
        let mut def = OcpDefinition::new(self.prediction_horizon);
        def.interval = self.grid();
        def.x_ref = self.x_target;
        def.stage_cost = if self.wrap_angle {
            StateCost::Embedding
        } else {
            StateCost::Linear
        };
        def.terminal_cost = if self.use_energy_for_terminal_cost {
            StateCost::Energy
        } else {
            def.stage_cost
        };
        def.q = self.q;
        def.r = self.r;
        def.q_terminal = self.q_final;
        def.scaling = self.scaling;
        let active = self.actuation.active_joint();
        for i in 0..NU {
            let limit = if NU == 1 || i == active {
                self.torque_limit
            } else if self.friction_compensation {
                self.friction_compensation_on_inactive_joint
            } else {
                T::ZERO
            };
            def.lbu[i] = -limit;
            def.ubu[i] = limit;
        }
        for i in 2..NX {
            def.lbx[i] = -self.velocity_max;
            def.ubx[i] = self.velocity_max;
            def.lbx_n[i] = -self.velocity_max_final;
            def.ubx_n[i] = self.velocity_max_final;
            def.soft[i] = self.soft_velocity_bounds;
        }
        def.soft_linear = self.soft_penalty_linear;
        def.soft_quadratic = self.soft_penalty_quadratic;
        def
    }
}

/// A covariance option that is not symmetric positive definite, named.
fn check_covariance<T: Real, const K: usize>(
    option: &'static str,
    a: &[[T; K]; K],
) -> Result<(), OptionError> {
    match covariance_defect(a) {
        None => Ok(()),
        Some((value, pivot)) => Err(OptionError::OutOfRange {
            option,
            value,
            range: if pivot {
                limits::COVARIANCE_PIVOT
            } else {
                limits::COVARIANCE_SYMMETRY
            },
        }),
    }
}

/// The QP solver chosen at run time by [`ControllerOptions::qp_solver`]. `NZ` is the dense
/// variable capacity of the active-set solver: `N * NU`, plus one per soft-bound row if soft
/// velocity bounds are used with it (`N * NU + 2 * N` for the pendulum).
#[derive(Clone)]
pub enum QpBackend<T, const NU: usize, const N: usize, const NZ: usize> {
    /// Full condensing and the dense active-set solver.
    Dense(CondensingActiveSet<T, NX, NU, N, NZ>),
    /// Partial condensing and the Riccati interior-point solver.
    Ipm(RiccatiIpm<T, NX, NU, N>),
}

impl<T: Real, const NU: usize, const N: usize, const NZ: usize> QpBackend<T, NU, N, NZ> {
    /// The backend, tolerance and mode the options ask for.
    pub fn from_options(options: &ControllerOptions<T, NU, N>) -> Self {
        let settings = QpSettings {
            tolerance: options.qp_solver_tolerance,
            mode: options.hpipm_mode,
            ..QpSettings::default()
        };
        match options.qp_solver {
            QpSolverKind::FullCondensingActiveSet => {
                QpBackend::Dense(CondensingActiveSet::new(settings))
            }
            QpSolverKind::PartialCondensingIpm { block_size } => {
                QpBackend::Ipm(RiccatiIpm::new(settings, block_size))
            }
        }
    }
}

impl<T: Real, const NU: usize, const N: usize, const NZ: usize> OcpQpSolver<T, NX, NU, N>
    for QpBackend<T, NU, N, NZ>
{
    fn prepare(&mut self, qp: &OcpQp<T, NX, NU, N>) -> Result<(), QpStatus> {
        match self {
            QpBackend::Dense(s) => s.prepare(qp),
            QpBackend::Ipm(s) => s.prepare(qp),
        }
    }

    fn feedback(
        &mut self,
        qp: &OcpQp<T, NX, NU, N>,
        x0: &[T; NX],
        sol: &mut OcpQpSolution<T, NX, NU, N>,
    ) -> QpStatus {
        match self {
            QpBackend::Dense(s) => s.feedback(qp, x0, sol),
            QpBackend::Ipm(s) => s.feedback(qp, x0, sol),
        }
    }

    fn reset(&mut self) {
        match self {
            QpBackend::Dense(s) => s.reset_working_set(),
            QpBackend::Ipm(s) => s.reset(),
        }
    }
}

/// What happened in the last call of [`Controller::control`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControlStatus {
    /// A solve ran and its solution is applied.
    Solved(NlpStatus),
    /// Between solves: the last torque is held (or the PID tracks the prediction).
    Held,
    /// The solve failed; the stored solution's next input is applied (fallback).
    Fallback(NlpStatus),
    /// The solve failed and no fallback is available: zero torque.
    Failed(NlpStatus),
    /// The measurement was not finite: zero torque.
    InvalidMeasurement,
}

/// The controller: options, model, solvers and the state kept between calls.
pub struct Controller<T, M, S, const NU: usize, const N: usize> {
    options: ControllerOptions<T, NU, N>,
    ocp: OcpDefinition<T, NX, NU, N>,
    model: M,
    sqp: SqpSolver<T, S, NX, NU, N>,
    ddp: DdpSolver<T, NX, NU, N>,
    /// The last good solution (for the fallback) and whether it exists.
    stored: Trajectory<T, NX, NU, N>,
    has_stored: bool,
    /// Consecutive fallback steps taken from `stored` (it is used up after `N`).
    fallback_steps: usize,
    /// Time of the last solve and of the last call, `None` before the first.
    last_solve: Option<T>,
    last_call: Option<T>,
    /// RTI: whether the preparation for the next feedback is done.
    prepared: bool,
    /// The interval between the last two solves: the lead time the preparation assumes.
    solve_interval: T,
    /// The last measurement as the solver saw it (angles on their branch).
    last_measured: [T; NX],
    /// The state handed to the solver at the last call (after estimation and delay).
    solver_state: [T; NX],
    /// Since when the state rests away from the target, and whether this call restarts for it.
    stall_since: Option<T>,
    unstick: bool,
    /// The input currently held.
    u_hold: [T; NU],
    pid_integral: T,
    last_status: ControlStatus,
    /// What an SQP iteration and an RTI preparation have cost lately on the caller's clock, us
    /// ([`learn`]): the forecasts by which a call's budget decides what still fits.
    iteration_us: u64,
    preparation_us: u64,
    feedback_us: u64,
    /// The inputs applied, for the delay compensation and the filter's time update.
    inputs: InputBuffer<T, NU>,
    /// The state estimator (`estimator = ekf`) and its noise model.
    ekf: Ekf<T>,
    ekf_settings: EkfSettings<T>,
}

impl<T, M, const NU: usize, const N: usize, const NZ: usize>
    Controller<T, M, QpBackend<T, NU, N, NZ>, NU, N>
where
    T: Real,
    M: OcpModel<T, NX, NU>,
{
    /// Builds the controller with the QP solver its options name.
    pub fn with_options(
        options: ControllerOptions<T, NU, N>,
        model: M,
    ) -> Result<Self, OptionError> {
        let qp = QpBackend::from_options(&options);
        Self::new(options, model, qp)
    }
}

impl<T, M, S, const NU: usize, const N: usize> Controller<T, M, S, NU, N>
where
    T: Real,
    M: OcpModel<T, NX, NU>,
    S: OcpQpSolver<T, NX, NU, N>,
{
    /// Builds the controller; rejects invalid options with an error naming the option.
    pub fn new(
        options: ControllerOptions<T, NU, N>,
        model: M,
        qp_solver: S,
    ) -> Result<Self, OptionError> {
        let (model, ocp) = Self::checked(&options, model)?;
        Ok(Self::assemble(options, model, ocp, qp_solver))
    }

    /// [`new`](Self::new) into `slot` (a static, say): the controller is written in place
    /// instead of being returned through the caller's stack (a `Result` of the whole controller
    /// there would be a copy of it, 30 KB on the firmware).
    pub fn new_in(
        slot: &mut core::mem::MaybeUninit<Self>,
        options: ControllerOptions<T, NU, N>,
        model: M,
        qp_solver: S,
    ) -> Result<&mut Self, OptionError> {
        let (model, ocp) = Self::checked(&options, model)?;
        Ok(slot.write(Self::assemble(options, model, ocp, qp_solver)))
    }

    /// The options checked, the model prepared and the OCP built from them.
    fn checked(
        options: &ControllerOptions<T, NU, N>,
        model: M,
    ) -> Result<(M, OcpDefinition<T, NX, NU, N>), OptionError> {
        options.validate()?;
        let ocp = options.ocp();
        if !ocp.is_valid() {
            return Err(OptionError::Invalid("prediction_horizon"));
        }
        let mut model = model;
        if options.disturbance_estimation && !model.set_disturbance(&[T::ZERO; JOINTS]) {
            // The prediction model takes no joint torques to add the estimate to.
            return Err(OptionError::Invalid("disturbance_estimation"));
        }
        Ok((model, ocp))
    }

    /// The controller from checked parts.
    #[inline(always)]
    fn assemble(
        options: ControllerOptions<T, NU, N>,
        model: M,
        ocp: OcpDefinition<T, NX, NU, N>,
        qp_solver: S,
    ) -> Self {
        let sqp_settings = SqpSettings {
            nlp_max_iter: options.nlp_max_iter,
            levenberg_marquardt: options.levenberg_marquardt,
            max_solve_time_us: seconds_to_us(options.max_solve_time),
            ..SqpSettings::default()
        };
        let ddp_settings = DdpSettings {
            nlp_max_iter: options.nlp_max_iter,
            max_solve_time_us: seconds_to_us(options.max_solve_time),
            ..DdpSettings::default()
        };
        Self {
            ocp,
            model,
            sqp: SqpSolver::new(sqp_settings, qp_solver),
            ddp: DdpSolver::new(ddp_settings),
            stored: Trajectory::constant(&[T::ZERO; NX]),
            has_stored: false,
            fallback_steps: 0,
            last_solve: None,
            last_call: None,
            prepared: false,
            solve_interval: options.mpc_cycle_dt,
            last_measured: [T::ZERO; NX],
            solver_state: [T::ZERO; NX],
            stall_since: None,
            unstick: false,
            u_hold: [T::ZERO; NU],
            pid_integral: T::ZERO,
            last_status: ControlStatus::Held,
            iteration_us: 0,
            preparation_us: 0,
            feedback_us: 0,
            inputs: InputBuffer::new(),
            ekf: Ekf::new(),
            ekf_settings: options.ekf_settings(),
            options,
        }
    }

    /// The options in force.
    pub fn options(&self) -> &ControllerOptions<T, NU, N> {
        &self.options
    }

    /// The model (its parameters may be changed in place between calls).
    pub fn model_mut(&mut self) -> &mut M {
        &mut self.model
    }

    /// The predicted trajectory of the last solve.
    pub fn prediction(&self) -> &Trajectory<T, NX, NU, N> {
        match self.options.solver_type {
            SolverType::Ddp => &self.ddp.w,
            _ => &self.sqp.w,
        }
    }

    /// The SQP solver (its last QP, iterate and statistics), for diagnostics.
    pub fn sqp(&self) -> &SqpSolver<T, S, NX, NU, N> {
        &self.sqp
    }

    /// QP iterations of the last solve.
    pub fn last_qp_iterations(&self) -> u32 {
        self.sqp.stats.qp_iterations
    }

    /// Status of the last call.
    pub fn last_status(&self) -> ControlStatus {
        self.last_status
    }

    /// Forgets everything learnt from earlier calls: the next call starts afresh.
    pub fn reset(&mut self) {
        self.sqp.qp_solver.reset();
        self.has_stored = false;
        self.fallback_steps = 0;
        self.solve_interval = self.options.mpc_cycle_dt;
        self.stall_since = None;
        self.unstick = false;
        self.last_solve = None;
        self.last_call = None;
        self.prepared = false;
        self.u_hold = [T::ZERO; NU];
        self.pid_integral = T::ZERO;
        self.last_status = ControlStatus::Held;
        self.ocp.x_ref = self.options.x_target;
        self.inputs.clear();
        self.ekf.reset();
        if self.options.disturbance_estimation {
            self.model.set_disturbance(&[T::ZERO; JOINTS]);
        }
    }

    /// The estimator (its state, disturbance and covariance), for diagnostics.
    pub fn estimator(&self) -> &Ekf<T> {
        &self.ekf
    }

    /// The model (its parameters and, with `disturbance_estimation`, the estimated disturbance).
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The state the solver was given at the last call: the measurement, filtered
    /// (`estimator`) and predicted over `delay_compensation`.
    pub fn solver_state(&self) -> &[T; NX] {
        &self.solver_state
    }

    /// The torque for both joints at time `t` for the measured state `x`. Always finite and
    /// within the bounds; exactly zero on the passive joint unless friction compensation is on.
    pub fn control<C: Clock>(&mut self, x: &[T; NX], t: T, clock: &C) -> [T; 2] {
        if !x.iter().all(|v| v.is_finite()) || !t.is_finite() {
            self.last_status = ControlStatus::InvalidMeasurement;
            self.prepared = false;
            if t.is_finite() {
                // Zero torque is what the plant gets now.
                self.inputs.push(t, [T::ZERO; NU]);
            }
            return [T::ZERO; 2];
        }
        let jumped = match self.last_call {
            None => true,
            // Time went backwards, or the controller was not called for a while (a reset).
            Some(last) => t < last || t - last > self.jump_threshold(),
        };
        let mut x = self.measured_state(x, jumped);
        if !jumped {
            self.filter_velocities(&mut x, t);
        }
        self.last_measured = x;
        let x = self.estimate(&x, t, jumped);
        self.solver_state = x;
        self.last_call = Some(t);
        // A pendulum resting away from the target sits in a local minimum of the short-horizon
        // problem: start over from a push, as after a jump.
        self.unstick = !jumped && self.stalled(&x, t);
        let jumped = jumped || self.unstick;
        if self.options.angle_limit.is_finite() {
            // The target follows the raw angles, which the limit checks judge.
            let measured = self.last_measured;
            self.aim(&measured, jumped);
        }
        if jumped {
            self.restart(&x);
        }
        let due = match self.last_solve {
            None => true,
            // A tolerance for rounding: f32 resolves only ~1e-7 |t|.
            Some(last) => {
                let slack = (self.options.mpc_cycle_dt * T::lit(CYCLE_TOLERANCE))
                    .max(T::lit(4.0) * T::EPSILON * t.abs());
                t - last >= self.options.mpc_cycle_dt - slack
            }
        };
        if due {
            let elapsed = self.last_solve.map_or(T::ZERO, |last| t - last);
            if elapsed > T::ZERO {
                self.solve_interval = elapsed;
            }
            self.last_solve = Some(t);
            // One budget for the whole call, warm start included.
            let mut deadline = Deadline::after(clock, self.sqp.settings.max_solve_time_us);
            deadline.expect(self.iteration_us);
            self.solve_step(&x, elapsed, jumped, clock, &mut deadline);
            self.iteration_us = learn(self.iteration_us, deadline.longest());
            self.pid_integral = T::ZERO;
        } else {
            self.last_status = ControlStatus::Held;
        }
        let u = if self.options.pd_tracking {
            self.pid(&x, t)
        } else {
            self.u_hold
        };
        self.inputs.push(t, u);
        self.torques(&u)
    }

    /// The state the solver is given for the measurement `z` at time `t`
    /// (`docs/estimator.md`): filtered by the EKF on the measurement's (delayed) time line, then
    /// predicted over `delay_compensation` with the inputs applied meanwhile. After a jump the
    /// inputs before it are unknown (someone else drove the plant) and the filter starts over.
    fn estimate(&mut self, z: &[T; NX], t: T, jumped: bool) -> [T; NX] {
        let delay = self.options.delay_compensation;
        if jumped {
            self.inputs.clear();
        }
        let mut x = *z;
        if self.options.estimator == Estimator::Ekf {
            let settings = self.ekf_settings;
            let ok = match self.last_call {
                Some(last) if !jumped && self.ekf.started() => {
                    let (ekf, model) = (&mut self.ekf, &self.model);
                    let mut ok = true;
                    self.inputs
                        .for_each_piece(last - delay, t - delay, |u, dt| {
                            ok = ok && ekf.predict(model, u, dt, &settings);
                        });
                    ok && self.ekf.update(z, &settings)
                }
                _ => false,
            };
            if !ok {
                self.ekf.restart(z, &settings);
            }
            x = self.ekf.state();
            if self.options.disturbance_estimation {
                self.model.set_disturbance(&self.ekf.disturbance());
            }
        }
        if delay > T::ZERO {
            x = self.inputs.predict(&self.model, &x, t - delay, t);
        }
        x
    }

    /// SQP-RTI: the preparation phase for the next feedback. Call it after the torque of
    /// [`control`](Self::control) has been handed out; if it is not called, `control` runs it
    /// before its feedback.
    /// `clock` is the one `control` gets: the preparation is timed on it, so that a later call
    /// knows whether a preparation still fits its budget.
    pub fn prepare<C: Clock>(&mut self, clock: &C) {
        if self.options.solver_type == SolverType::SqpRti && !self.prepared {
            self.prepared = self.prepare_timed(clock, self.solve_interval);
        }
    }

    /// The forecast of an RTI preparation and feedback in one call, us.
    fn rti_step_us(&self) -> u64 {
        self.preparation_us.saturating_add(self.feedback_us)
    }

    /// The RTI preparation, timed on `clock` for the forecast.
    fn prepare_timed<C: Clock>(&mut self, clock: &C, elapsed: T) -> bool {
        let start = clock.micros();
        clock.charge(cost::LINEARIZATION_US);
        let status = self.sqp.prepare(&self.model, &self.ocp, elapsed);
        self.preparation_us = learn(self.preparation_us, clock.micros().saturating_sub(start));
        status == NlpStatus::Success
    }

    fn jump_threshold(&self) -> T {
        // Several missed cycles mean the plant was driven by someone else meanwhile.
        const MISSED_CYCLES: f64 = 5.0;
        (self.options.mpc_cycle_dt * T::lit(MISSED_CYCLES)).max(T::lit(MISSED_CYCLES * 0.002))
    }

    /// The measurement as the solver sees it: with `wrap_angle` or `wrap_measurement`, each
    /// angle is taken within `pi` of its target, so that the cost never asks for extra turns.
    /// With hysteresis: an angle stays on the branch of the previous measurement while it is
    /// within `1.5 pi` of the target, so that it does not flip sides at every crossing of the
    /// bottom.
    fn measured_state(&self, x: &[T; NX], jumped: bool) -> [T; NX] {
        // How far past the half turn an angle may go before it is taken back.
        const HYSTERESIS: f64 = 1.5 * core::f64::consts::PI;
        let mut x = *x;
        if self.options.angle_limit.is_finite()
            || !(self.options.wrap_angle || self.options.wrap_measurement)
        {
            return x;
        }
        for i in 0..2 {
            let target = self.options.x_target[i];
            let nearest = target + wrap_pi(x[i] - target);
            let continued = self.last_measured[i] + wrap_pi(x[i] - self.last_measured[i]);
            x[i] = if !jumped && (continued - target).abs() <= T::lit(HYSTERESIS) {
                continued
            } else {
                nearest
            };
        }
        x
    }

    /// With an angle window: the upright target for this measurement, at the whole turn nearest
    /// each measured angle among the targets at least half a turn inside the window. The
    /// current target is kept while the angle is within `HYSTERESIS` of it, so that it does not
    /// flip at every crossing of the bottom.
    fn aim(&mut self, x: &[T; NX], jumped: bool) {
        // How far past the half turn an angle may go before the target moves a turn.
        const HYSTERESIS: f64 = 1.5 * core::f64::consts::PI;
        let two_pi = T::lit(core::f64::consts::TAU);
        let room = self.options.angle_limit - T::lit(core::f64::consts::PI);
        let mut changed = false;
        for i in 0..2 {
            let base = self.options.x_target[i];
            let current = self.ocp.x_ref[i];
            let keep =
                !jumped && current.abs() <= room && (x[i] - current).abs() <= T::lit(HYSTERESIS);
            if keep {
                continue;
            }
            // The turns whose target has its half turn of room, and the nearest of them (a
            // clamp, not a search: the measurement may be any finite number).
            let fewest = -((room + base) / two_pi).floor();
            let most = ((room - base) / two_pi).floor();
            let nearest = ((x[i] - base) / two_pi + T::lit(0.5)).floor();
            let turns = if fewest <= most {
                nearest.max(fewest).min(most)
            } else {
                // No turn has room (a target far outside the window): the one nearest zero.
                (-base / two_pi + T::lit(0.5)).floor()
            };
            let target = base + turns * two_pi;
            if target != current {
                self.ocp.x_ref[i] = target;
                changed = true;
            }
        }
        if changed {
            // The prepared QP aimed elsewhere.
            self.prepared = false;
        }
    }

    /// The upright target the solves aim at now (`x_target`, or with an angle window the one
    /// nearest the raw angles).
    pub fn target(&self) -> &[T; NX] {
        &self.ocp.x_ref
    }

    /// True once the state has rested away from the target for a while.
    fn stalled(&mut self, x: &[T; NX], t: T) -> bool {
        // Slower than this on both joints is at rest, rad/s.
        const REST_SPEED: f64 = 0.5;
        // Farther than this from the target on either angle is away, rad.
        const AWAY: f64 = 0.5;
        // Resting away this long is a stall, s.
        const STALL_TIME: f64 = 0.5;
        let resting = x[2].abs() < T::lit(REST_SPEED) && x[3].abs() < T::lit(REST_SPEED);
        let away = (0..2).any(|i| wrap_pi(x[i] - self.options.x_target[i]).abs() > T::lit(AWAY));
        if !(resting && away) {
            self.stall_since = None;
            return false;
        }
        let since = *self.stall_since.get_or_insert(t);
        if t - since > T::lit(STALL_TIME) {
            self.stall_since = None;
            return true;
        }
        false
    }

    /// Blends the measured velocities with the ones the last solution predicted for time `t`
    /// (`velocity_filter` is the prediction's weight): a model-based low-pass against noise.
    fn filter_velocities(&self, x: &mut [T; NX], t: T) {
        let beta = self.options.velocity_filter;
        if beta == T::ZERO || !self.has_stored {
            return;
        }
        let Some(last) = self.last_solve else {
            return;
        };
        let mut predicted = self.stored;
        predicted.shift_time(t - last, &self.ocp.interval);
        for i in 2..NX {
            x[i] = (T::ONE - beta) * x[i] + beta * predicted.x[0][i];
        }
    }

    /// Starts over from `x`: a fresh guess and, with `warm_start`, a full SQP solve.
    fn restart(&mut self, x: &[T; NX]) {
        let mut guess = Trajectory::constant(x);
        guess.roll_out(&self.model, x, &self.ocp.interval);
        self.sqp.set_guess(&guess);
        self.ddp.set_guess(&guess);
        self.prepared = false;
        self.has_stored = false;
        self.last_solve = None;
        self.pid_integral = T::ZERO;
    }

    fn solve_step<C: Clock>(
        &mut self,
        x: &[T; NX],
        elapsed: T,
        jumped: bool,
        clock: &C,
        deadline: &mut Deadline,
    ) {
        // Keep the stored angles on the same branch as the measurement.
        self.align_branch(x);
        // RTI: the budget ran out before the preparation.
        let mut deferred = false;
        let status = match self.options.solver_type {
            SolverType::Sqp => {
                if jumped && self.options.warm_start {
                    self.warm_start(x, clock, deadline);
                }
                self.sqp.w.shift_time(elapsed, &self.ocp.interval);
                self.sqp
                    .solve_within(&self.model, &self.ocp, x, clock, deadline)
            }
            SolverType::Ddp => {
                self.ddp.w.shift_time(elapsed, &self.ocp.interval);
                self.ddp
                    .solve_within(&self.model, &self.ocp, x, clock, deadline)
            }
            SolverType::SqpRti => {
                if jumped && self.options.warm_start {
                    let warm = self.warm_start(x, clock, deadline);
                    if warm.is_usable() && deadline.fits(clock, self.rti_step_us()) {
                        self.prepared = self.prepare_timed(clock, T::ZERO);
                    }
                }
                if !self.prepared {
                    if deadline.fits(clock, self.rti_step_us()) {
                        let lag = if self.has_stored { elapsed } else { T::ZERO };
                        self.prepared = self.prepare_timed(clock, lag);
                    } else {
                        // Anytime: no time left for a preparation in this call.
                        deferred = true;
                    }
                }
                let status = if deferred {
                    NlpStatus::Timeout
                } else if self.prepared {
                    let start = clock.micros();
                    let status = self.sqp.feedback(x);
                    clock.charge(
                        cost::QP_SOLVE_US
                            + cost::QP_ITERATION_US * u64::from(self.sqp.stats.qp_iterations),
                    );
                    let spent = clock.micros().saturating_sub(start);
                    self.feedback_us = learn(self.feedback_us, spent);
                    status
                } else {
                    NlpStatus::QpFailure(crate::qp::QpStatus::NumericalFailure)
                };
                self.prepared = false;
                status
            }
        };
        let solution = *self.prediction();
        let ok = status.is_usable() && solution.is_finite() && self.is_plausible(&solution);
        if deferred {
            // The stored plan's next input if there is one, else zero torque; the iterate is
            // kept for the preparation in `prepare` (after this call) or the next call.
            if self.options.fallback_on_solver_fail && self.has_stored && self.fallback_steps < N {
                self.stored.shift_left_zero(&self.model, &self.ocp.interval);
                self.fallback_steps += 1;
                self.u_hold = self.clip(&self.stored.u[0]);
                self.last_status = ControlStatus::Fallback(status);
            } else {
                self.u_hold = [T::ZERO; NU];
                self.has_stored = false;
                self.last_status = ControlStatus::Failed(status);
            }
        } else if ok {
            self.stored = solution;
            self.has_stored = true;
            self.u_hold = self.clip(&solution.u[0]);
            self.last_status = ControlStatus::Solved(status);
            self.fallback_steps = 0;
        } else if self.options.fallback_on_solver_fail && self.has_stored && self.fallback_steps < N
        {
            self.stored.shift_left_zero(&self.model, &self.ocp.interval);
            self.fallback_steps += 1;
            self.u_hold = self.clip(&self.stored.u[0]);
            self.last_status = ControlStatus::Fallback(status);
            let inputs = self.stored;
            self.restart_solvers(x, &inputs);
        } else {
            self.u_hold = [T::ZERO; NU];
            self.has_stored = false;
            self.restart_solvers(x, &Trajectory::constant(x));
            self.last_status = ControlStatus::Failed(status);
        }
    }

    /// The warm start after a (re)start: full SQP solves from several input guesses (none, and
    /// a constant push either way), keeping the cheapest plausible solution. One guess alone
    /// can stall in the symmetric local minimum of a pendulum hanging at rest.
    fn warm_start<C: Clock>(
        &mut self,
        x: &[T; NX],
        clock: &C,
        deadline: &mut Deadline,
    ) -> NlpStatus {
        // Fractions of the input bound that the guesses push with.
        const PUSHES: [f64; 3] = [0.0, 0.5, -0.5];
        let mut best: Option<(T, Trajectory<T, NX, NU, N>, NlpStatus)> = None;
        for push in PUSHES {
            if self.unstick && push == 0.0 {
                // Standing still is what got it stuck.
                continue;
            }
            if best.is_some() && deadline.passed(clock) {
                // Anytime: the best guess so far is what there is time for.
                break;
            }
            let mut guess = Trajectory::constant(x);
            for u in guess.u.iter_mut() {
                for (i, ui) in u.iter_mut().enumerate() {
                    *ui = T::lit(push) * self.ocp.ubu[i];
                }
            }
            clock.charge(cost::EVALUATION_US);
            guess.roll_out(&self.model, x, &self.ocp.interval);
            if !guess.is_finite() {
                continue;
            }
            if best.is_none() && !deadline.fits(clock, self.iteration_us) {
                // Not even one iteration fits: this guess, unsolved, is the start the next
                // iterations improve on.
                self.sqp.set_guess(&guess);
                return NlpStatus::Timeout;
            }
            self.sqp.set_guess(&guess);
            let status = self
                .sqp
                .solve_within(&self.model, &self.ocp, x, clock, deadline);
            let cost = self.sqp.stats.cost;
            let usable =
                status.is_usable() && self.sqp.w.is_finite() && self.is_plausible(&self.sqp.w);
            if usable && best.as_ref().is_none_or(|(c, _, _)| cost < *c) {
                best = Some((cost, self.sqp.w, status));
            }
        }
        match best {
            Some((_, w, status)) => {
                self.sqp.set_guess(&w);
                status
            }
            None => NlpStatus::MaxIterations,
        }
    }

    /// A prediction whose speeds far exceed the bounds has diverged (the linearisation was too
    /// far off): it is treated as a failed solve.
    fn is_plausible(&self, w: &Trajectory<T, NX, NU, N>) -> bool {
        // Soft bounds may be exceeded a little, a diverged iterate exceeds them many times over.
        const DIVERGENCE_FACTOR: f64 = 2.0;
        let limit = T::lit(DIVERGENCE_FACTOR)
            * self
                .options
                .velocity_max
                .max(self.options.velocity_max_final);
        (0..=N).all(|k| w.node(k)[2].abs() <= limit && w.node(k)[3].abs() <= limit)
    }

    /// After a failure the solvers start again from the measurement, with the inputs of `guess`
    /// rolled out (a consistent, finite iterate).
    fn restart_solvers(&mut self, x: &[T; NX], guess: &Trajectory<T, NX, NU, N>) {
        let mut guess = *guess;
        guess.roll_out(&self.model, x, &self.ocp.interval);
        if !guess.is_finite() {
            guess = Trajectory::constant(x);
        }
        self.sqp.set_guess(&guess);
        self.ddp.set_guess(&guess);
        self.prepared = false;
    }

    /// Shifts the angles of the solvers' iterates by whole turns so that node 0 is within `pi`
    /// of the measurement (the measurement may have been wrapped).
    fn align_branch(&mut self, x: &[T; NX]) {
        let two_pi = T::lit(core::f64::consts::TAU);
        for w in [&mut self.sqp.w, &mut self.ddp.w, &mut self.stored] {
            for i in 0..2 {
                let turns = ((x[i] - w.x[0][i]) / two_pi + T::lit(0.5)).floor();
                if turns != T::ZERO {
                    let shift = turns * two_pi;
                    for node in w.x.iter_mut() {
                        node[i] += shift;
                    }
                    w.x_n[i] += shift;
                }
            }
        }
    }

    /// PID on the active joint toward the predicted state at the current time.
    fn pid(&mut self, x: &[T; NX], t: T) -> [T; NU] {
        let since = self.last_solve.map_or(T::ZERO, |s| t - s);
        let mut target = *self.prediction();
        target.shift_time(since, &self.ocp.interval);
        let j = self.options.actuation.active_joint();
        let e = target.x[0][j] - x[j];
        let de = target.x[0][2 + j] - x[2 + j];
        self.pid_integral += e * self.options.outer_cycle_dt;
        let mut u = [T::ZERO; NU];
        let index = if NU == 1 { 0 } else { j };
        u[index] = self.options.pd_kp * e
            + self.options.pd_kd * de
            + self.options.pd_ki * self.pid_integral;
        self.clip(&u)
    }

    fn clip(&self, u: &[T; NU]) -> [T; NU] {
        let mut out = [T::ZERO; NU];
        for i in 0..NU {
            let v = if u[i].is_finite() { u[i] } else { T::ZERO };
            out[i] = v.clamp(self.ocp.lbu[i], self.ocp.ubu[i]);
        }
        out
    }

    /// The joint torques of an input.
    fn torques(&self, u: &[T; NU]) -> [T; 2] {
        let mut tau = [T::ZERO; 2];
        if NU == 1 {
            tau[self.options.actuation.active_joint()] = u[0];
        } else {
            for (i, t) in tau.iter_mut().enumerate().take(NU.min(2)) {
                *t = u[i];
            }
        }
        tau
    }
}

/// A solve is due this fraction of a cycle early (timestamps jitter and round).
const CYCLE_TOLERANCE: f64 = 1e-3;

/// `a` wrapped into `[-pi, pi)`.
pub fn wrap_pi<T: Real>(a: T) -> T {
    let two_pi = T::lit(core::f64::consts::TAU);
    let pi = T::lit(core::f64::consts::PI);
    let w = a - two_pi * ((a + pi) / two_pi).floor();
    // Rounding can land exactly on the open end.
    if w >= pi {
        w - two_pi
    } else if w < -pi {
        w + two_pi
    } else {
        w
    }
}

/// A time budget in whole microseconds, rounded up: any positive budget is at least 1 us (0 is
/// the solvers' "unlimited", which a validated `max_solve_time` never asks for).
/// A cost forecast updated with a new measurement `us` (`0`: none): the longest lately, each
/// measurement forgetting `1 / FORGET` of the old forecast, and counting at most `SPIKE` times
/// the forecast (a one-off preemption of the host must not stop the warm starts for good). The
/// first measurement is taken as it is.
fn learn(forecast: u64, us: u64) -> u64 {
    const FORGET: u64 = 8;
    const SPIKE: u64 = 4;
    match (forecast, us) {
        (_, 0) => forecast,
        (0, _) => us,
        _ => us
            .min(SPIKE.saturating_mul(forecast))
            .max(forecast - forecast / FORGET),
    }
}

fn seconds_to_us<T: Real>(s: T) -> u64 {
    let us = libm::ceil(s.to_f64() * 1e6);
    if us.is_finite() && us > 0.0 {
        us as u64
    } else {
        1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    type Options = ControllerOptions<f64, 1, 20>;

    #[test]
    fn presets_are_valid_and_follow_the_submission() {
        let p = Options::pendubot();
        p.validate().unwrap();
        assert_eq!(p.actuation, Actuation::Shoulder);
        assert_eq!(p.r, [1e-5]);
        assert_eq!(p.nlp_max_iter, 40);
        assert!(p.fallback_on_solver_fail);
        let a = Options::acrobot();
        a.validate().unwrap();
        assert_eq!(a.actuation, Actuation::Elbow);
        assert_eq!(a.r, [1e-6]);
        let ocp = a.ocp();
        assert_eq!((ocp.lbu[0], ocp.ubu[0]), (-6.0, 6.0));
        assert_eq!((ocp.lbx[2], ocp.ubx[3]), (-30.0, 30.0));
        assert!(ocp.lbx[0].is_infinite());
    }

    /// The error of `o.validate()`, as (option, value), or a panic naming what it was.
    fn out_of_range<const NU: usize>(o: &ControllerOptions<f64, NU, 20>) -> (&'static str, f64) {
        match o.validate() {
            Err(OptionError::OutOfRange { option, value, .. }) => (option, value),
            other => panic!("expected an out-of-range error, got {other:?}"),
        }
    }

    #[test]
    fn out_of_range_options_name_the_option_and_the_value() {
        type Breaker = fn(&mut Options);
        let cases: [(&str, f64, Breaker); 43] = [
            ("prediction_horizon", 0.0, |o| o.prediction_horizon = 0.0),
            ("prediction_horizon", 1e-300, |o| {
                o.prediction_horizon = 1e-300
            }),
            ("prediction_horizon", 1e300, |o| {
                o.prediction_horizon = 1e300
            }),
            ("prediction_horizon", f64::NAN, |o| {
                o.prediction_horizon = f64::NAN
            }),
            ("nlp_max_iter", 0.0, |o| o.nlp_max_iter = 0),
            ("nlp_max_iter", 4e9, |o| o.nlp_max_iter = 4_000_000_000),
            ("max_solve_time", 0.0, |o| o.max_solve_time = 0.0),
            ("max_solve_time", -1e-3, |o| o.max_solve_time = -1e-3),
            ("max_solve_time", f64::INFINITY, |o| {
                o.max_solve_time = f64::INFINITY
            }),
            ("max_solve_time", 1e3, |o| o.max_solve_time = 1e3),
            ("scaling", -1.0, |o| o.scaling[7] = -1.0),
            ("scaling", 1e13, |o| o.scaling[0] = 1e13),
            ("friction_compensation_on_inactive_joint", 0.6, |o| {
                o.friction_compensation_on_inactive_joint = 0.6
            }),
            ("friction_compensation_on_inactive_joint", 1e300, |o| {
                o.friction_compensation_on_inactive_joint = 1e300
            }),
            ("friction_compensation_on_inactive_joint", -0.1, |o| {
                o.friction_compensation_on_inactive_joint = -0.1
            }),
            ("mpc_cycle_dt", -1e-3, |o| o.mpc_cycle_dt = -1e-3),
            ("mpc_cycle_dt", 1e300, |o| o.mpc_cycle_dt = 1e300),
            ("velocity_filter", 1.0, |o| o.velocity_filter = 1.0),
            ("velocity_filter", -0.5, |o| o.velocity_filter = -0.5),
            ("outer_cycle_dt", 0.0, |o| o.outer_cycle_dt = 0.0),
            ("outer_cycle_dt", 2.0, |o| o.outer_cycle_dt = 2.0),
            ("pd_kp", 1e7, |o| o.pd_kp = 1e7),
            ("pd_kd", -1.0, |o| o.pd_kd = -1.0),
            ("pd_ki", f64::NAN, |o| o.pd_ki = f64::NAN),
            ("levenberg_marquardt", 1e13, |o| {
                o.levenberg_marquardt = 1e13
            }),
            ("qp_solver", 0.0, |o| {
                o.qp_solver = QpSolverKind::PartialCondensingIpm { block_size: 0 }
            }),
            ("qp_solver", 21.0, |o| {
                o.qp_solver = QpSolverKind::PartialCondensingIpm { block_size: 21 }
            }),
            ("qp_solver_tolerance", 0.0, |o| o.qp_solver_tolerance = 0.0),
            ("qp_solver_tolerance", 2.0, |o| o.qp_solver_tolerance = 2.0),
            ("velocity_max", -3.0, |o| o.velocity_max = -3.0),
            ("velocity_max", 1e3, |o| o.velocity_max = 1e3),
            ("velocity_max_final", 0.0, |o| o.velocity_max_final = 0.0),
            ("soft_penalty_linear", 1e13, |o| {
                o.soft_penalty_linear = 1e13
            }),
            ("soft_penalty_quadratic", -1.0, |o| {
                o.soft_penalty_quadratic = -1.0
            }),
            ("torque_limit", 0.0, |o| o.torque_limit = 0.0),
            ("torque_limit", 100.0, |o| o.torque_limit = 100.0),
            ("torque_limit", 6.001, |o| o.torque_limit = 6.001),
            ("q", -1.0, |o| o.q[1] = -1.0),
            ("q", 1e13, |o| o.q[0] = 1e13),
            ("r", f64::INFINITY, |o| o.r[0] = f64::INFINITY),
            ("q_final", f64::NAN, |o| o.q_final[3] = f64::NAN),
            ("x_target", 1e3, |o| o.x_target[2] = 1e3),
            ("x_target", -1e300, |o| o.x_target[0] = -1e300),
        ];
        for (name, value, break_it) in cases {
            let mut o = Options::pendubot();
            break_it(&mut o);
            let (option, got) = out_of_range(&o);
            assert_eq!(option, name);
            assert!(
                got == value || (got.is_nan() && value.is_nan()),
                "{name}: {got} for {value}"
            );
        }
    }

    #[test]
    fn friction_compensation_needs_two_inputs() {
        let mut o = Options::pendubot();
        o.friction_compensation = true;
        assert_eq!(
            o.validate(),
            Err(OptionError::Invalid("friction_compensation"))
        );
        let mut o = ControllerOptions::<f64, 2, 20>::pendubot();
        o.friction_compensation = true;
        o.validate().unwrap();
    }

    #[test]
    fn the_bounds_themselves_are_allowed() {
        let mut o = ControllerOptions::<f64, 2, 20>::pendubot();
        o.friction_compensation = true;
        o.friction_compensation_on_inactive_joint = limits::PASSIVE_FRICTION_ALLOWANCE;
        o.torque_limit = limits::MOTOR_TORQUE_LIMIT;
        o.prediction_horizon = limits::MAX_PREDICTION_HORIZON;
        o.mpc_cycle_dt = 0.0;
        o.max_solve_time = 1e-12;
        o.q = [limits::MAX_WEIGHT; NX];
        o.x_target = [-limits::MAX_STATE, limits::MAX_STATE, 0.0, 0.0];
        o.validate().unwrap();
        o.friction_compensation_on_inactive_joint = 0.5000001;
        assert_eq!(
            out_of_range(&o),
            ("friction_compensation_on_inactive_joint", 0.5000001)
        );
    }

    #[test]
    fn the_error_message_gives_the_option_the_value_and_the_range() {
        let mut o = Options::pendubot();
        o.torque_limit = 100.0;
        let text = o.validate().unwrap_err().to_string();
        assert_eq!(
            text,
            "controller option `torque_limit` = 100 is outside its allowed range (0, 6] \
             (6 N m: the motor's torque limit)"
        );
        let mut o = ControllerOptions::<f64, 2, 20>::pendubot();
        o.friction_compensation_on_inactive_joint = 40.0;
        let text = o.validate().unwrap_err().to_string();
        assert!(
            text.contains("= 40 ") && text.contains("[0, 0.5]"),
            "{text}"
        );
        assert!(text.contains("friction compensation"), "{text}");
        let mut o = Options::pendubot();
        o.velocity_filter = 1.0;
        let text = o.validate().unwrap_err().to_string();
        assert!(text.ends_with("range [0, 1)"), "{text}");
        let mut o = Options::pendubot();
        o.prediction_horizon = 1e-300;
        let text = o.validate().unwrap_err().to_string();
        assert!(text.contains("= 1e-300 is outside"), "{text}");
        o.prediction_horizon = 0.5;
        o.q[0] = -2.5e13;
        let text = o.validate().unwrap_err().to_string();
        assert!(
            text.contains("= -2.5e13 is outside its allowed range [0, 1e12]"),
            "{text}"
        );
    }

    #[test]
    fn ranges_include_their_ends_as_declared() {
        let r = Range::above(0.0, 1.0);
        assert!(!r.contains(0.0) && r.contains(1e-300) && r.contains(1.0));
        assert!(!r.contains(1.0000001) && !r.contains(f64::NAN));
        let r = Range::below(0.0, 1.0);
        assert!(r.contains(0.0) && !r.contains(1.0));
        assert!(!Range::closed(-1.0, 1.0).contains(f64::NEG_INFINITY));
    }

    #[test]
    fn any_positive_budget_is_a_budget() {
        // 0 would be unlimited: a budget rounds up to at least one microsecond.
        assert_eq!(seconds_to_us(1e-12), 1);
        assert_eq!(seconds_to_us(0.9e-6), 1);
        assert_eq!(seconds_to_us(1.5e-6), 2);
        assert_eq!(seconds_to_us(0.01), 10_000);
        assert_eq!(seconds_to_us(1e-9f32), 1);
        let mut o = Options::pendubot();
        o.max_solve_time = 1e-9;
        o.validate().unwrap();
    }

    #[test]
    fn nonuniform_grid_grows_linearly_and_sums_to_the_horizon() {
        let mut o = Options::pendubot();
        o.nonuniform_grid = true;
        let dt = o.grid();
        let total: f64 = dt.iter().sum();
        assert!((total - 0.5).abs() < 1e-12);
        for n in 1..20 {
            assert!((dt[n] - dt[n - 1] - dt[0]).abs() < 1e-12);
        }
        o.nonuniform_grid = false;
        assert!(o.grid().iter().all(|&d| (d - 0.025).abs() < 1e-15));
    }

    #[test]
    fn wrap_pi_maps_into_the_half_open_interval() {
        for k in -5..=5 {
            for &a in &[0.0, 1.0, -3.0, 3.1, core::f64::consts::PI] {
                let w = wrap_pi(a + k as f64 * core::f64::consts::TAU);
                assert!(
                    (-core::f64::consts::PI..core::f64::consts::PI).contains(&w),
                    "{a} {k} -> {w}"
                );
                assert!((libm::sin(w) - libm::sin(a)).abs() < 1e-9);
            }
        }
    }
}
