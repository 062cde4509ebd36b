//! Every option of the seed paper's controller (Burchard and Stark, "Real-Time Model
//! Predictive Control for the Swing-Up Problem of an Underactuated Double Pendulum", its
//! "Controller Options" table), typed, with the presets, the allowed ranges and the mapping to
//! the OCP ([`ControllerOptions::ocp`]).

use crate::estimator::JOINTS;
use crate::estimator::{covariance_defect, EkfSettings};
use generated::cost_term;
use mpc_runtime::nlp::OcpDefinition;
use mpc_runtime::qp::IpmMode;
use mpc_runtime::Real;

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
    /// Differential dynamic programming to convergence at every control step (a build with the
    /// feature `ddp`, on by default; [`ControllerOptions::validate`] refuses it without).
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
    /// Adds to the terminal cost the infinite-horizon LQR cost-to-go of the stage cost at the
    /// target, from the prediction model linearised there over the last interval
    /// (`use_lqr_for_terminal_cost`; ours, not the seed's; off in every preset, measured in
    /// `docs/estimator.md` §5; a build with the feature `lqr`, on by default).
    pub use_lqr_for_terminal_cost: bool,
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
    /// Longest measurement delay the controller estimates online, s (`delay_estimation`, 0:
    /// none): the delay compensation then predicts over `delay_compensation` plus the
    /// estimated delay, so `delay_compensation` is then the lead beyond the delay the
    /// measurements show (`docs/estimator.md` §2).
    pub delay_estimation: T,
    /// What the solver sees as the current state (`estimator`).
    pub estimator: Estimator,
    /// The estimator also estimates a constant disturbance torque per joint, which the
    /// prediction model adds (offset-free MPC, `docs/estimator.md` §3). Needs `estimator = ekf`
    /// and a prediction model that takes joint torques.
    pub disturbance_estimation: bool,
    /// The prediction model's inertial parameters, motor inertia and damping are identified
    /// online from the measured motion and the applied torques, and the model follows the
    /// estimate (`parameter_estimation`, `docs/estimator.md` §6). Needs a prediction model
    /// whose parameters are runtime values (not one with them folded at build time); a build
    /// with the feature `identification`, on by default.
    pub parameter_estimation: bool,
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
    /// Fastest joint speed a measurement may show to be planned from, rad/s: [`MAX_STATE`]. A
    /// faster one (a glitch of the measurement, a plant out of control) is answered with zero
    /// torque at once (`ControlStatus::OutOfRange`), not solved for.
    pub const MAX_MEASURED_SPEED: f64 = MAX_STATE;
    /// Coarsest rounding of a measured raw angle that is planned from, rad: an angle `q` with
    /// `|q| * epsilon` (of the controller's number type) beyond it has lost its trigonometry
    /// (f32: beyond about 8 400 rad, f64: 4.5e12) and is answered like a speed beyond
    /// [`MAX_MEASURED_SPEED`].
    pub const ANGLE_RESOLUTION: f64 = 1e-3;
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
    pub fn diagonal<T: mpc_runtime::Real, const K: usize>(v: [f64; K]) -> [[T; K]; K] {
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
    /// Acrobot prediction horizon, s. Measured 2026-12-15 (mean scores, seeds 0-9 unless
    /// said): simulation stage 0.75 / 0.8 / 0.85 / 0.9 / 1.0 s scored 0.745 / 0.751 / 0.747 /
    /// 0.736 / 0.684, and 0.8 against 0.9 s 0.756 against 0.735 on seeds 10-19 and 0.745
    /// against 0.729 within a 1.5 ms budget; real-system stage (hardware preset) 0.7 / 0.75 /
    /// 0.8 / 0.85 / 0.9 / 1.0 s scored 0.688 / 0.689 / 0.694 / 0.681 / 0.678 / 0.656, and 0.8
    /// against 0.9 s 0.693 against 0.662 on seeds 10-19.
    pub const ACROBOT_HORIZON: f64 = 0.8;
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
    /// acrobot 0.7355 -> 0.7369, real-system stage acrobot 0.6780 -> 0.6815. More velocity
    /// process noise lets the acrobot pass more delay and model levels but fewer velocity-noise
    /// levels (`docs/estimator.md` §5).
    pub const PROCESS_NOISE: [f64; 4] = [1e-6, 1e-6, 10.0, 10.0];
    /// The EKF's measurement noise variances in the tuned presets: velocities with a sigma of
    /// 1 rad/s (twice the robustness sweep's largest), so that the velocity comes mostly from the
    /// precise angles' change and the noisy measured velocity weighs little (see
    /// [`PROCESS_NOISE`]).
    pub const MEASUREMENT_NOISE: [f64; 4] = [1e-6, 1e-6, 1.0, 1.0];
    /// The pendubot's `delay_compensation`, s. With the linear cost (before
    /// [`PENDUBOT_WRAP_ANGLE`]), 25 ms: with the noise model above, on the robustness benchmark
    /// (seed 0, full grid) 0.884 -> 0.960 overall (time delay 57.1 % -> 100 %, model inaccuracy
    /// 78.1 % -> 80.5 %; with 20 ms 0.944), and its competition score (seeds 0-9) 0.7448 ->
    /// 0.7484 (20 ms: 0.7451). With the embedding cost, the soft bound of
    /// [`PENDUBOT_VELOCITY_MAX`] and the delay estimated online
    /// ([`PENDUBOT_DELAY_ESTIMATION`]), measured 2026-12-21 (competition seeds 0-9 / 10-19;
    /// robustness seed 0, full grid, model inaccuracy): 0 ms 0.8103 / 0.8073, 79.5 % (167 of
    /// 210, under 80 %); 5 ms 0.8066 / 0.8002, 80.5 %; 10 ms 0.7913 / 0.7908, 81.4 %; 15 ms
    /// 0.7787 / 0.7801; 25 ms (without the estimation) 0.7730 / 0.7429. The acrobot's
    /// competition score fell to 0.6834 with 20 ms (0.7369 without), so the acrobot has none: 8
    /// ms or more would take its time delay criterion from 15 to 19 of 21 levels, but any of it
    /// costs the competition (`docs/estimator.md` §5).
    pub const PENDUBOT_DELAY_COMPENSATION: f64 = 0.005;
    /// The pendubot's `delay_estimation`, s: as the acrobot's
    /// ([`ACROBOT_DELAY_ESTIMATION`]); with 0 ms of compensation it took the time delay
    /// criterion (seed 0, full grid) from 57.1 % to 100 %, and the competition scores (seeds
    /// 0-9 and 10-19) stayed the same to the last digit (2026-12-21).
    pub const PENDUBOT_DELAY_ESTIMATION: f64 = ACROBOT_DELAY_ESTIMATION;
    /// The pendubot's `wrap_angle`: the embedding cost `(sin q, cos q)`, whose pull saturates
    /// away from upright, swings up faster after a reset (competition seeds 0-9, the 150 resets:
    /// time below the line after a reset median 0.54 s, mean 0.64 s, against 0.88 s and 0.88 s
    /// with the linear cost). Measured 2026-12-21, competition (seeds 0-9 / 10-19): the tuned
    /// preset of then (linear cost, 25 ms of delay compensation, 30 rad/s soft bound) 0.7484 /
    /// 0.7423; with the embedding cost 0.7690 / 0.7614 (0.7592 on seeds 0-9 before the
    /// controller judged divergence against the measured speed: seed 4 lost 6 s spinning,
    /// unpowered, after three resets), with full SQP (`nlp_max_iter` 40) as well 0.7899 /
    /// 0.7888, without the delay compensation 0.8054 / 0.8093 (full SQP: 0.7999 / 0.8092 with
    /// the 50 rad/s bound, against 0.8103 / 0.8073 for SQP-RTI); see
    /// [`PENDUBOT_DELAY_COMPENSATION`] and [`PENDUBOT_VELOCITY_MAX`] for the rest.
    pub const PENDUBOT_WRAP_ANGLE: bool = true;
    /// The pendubot's Levenberg-Marquardt damping (`levenberg_marquardt`) of its SQP-RTI: one
    /// full Gauss-Newton step per control call, with no line search and an input weight `r` of
    /// only `1e-5`, jumps between bang-bang plans from call to call; the damping keeps each step
    /// near the last plan (a proximal term). Measured 2026-12-21, damping 0 / 10 / 20 / 30 / 100:
    /// competition (seeds 0-9) 0.8066 / **0.8150** / 0.8205 / 0.8198 / 0.8144, (seeds 10-19)
    /// 0.8002 / **0.8158** / - / 0.8205 / 0.8135; robustness (seed 0, full grid) model
    /// inaccuracy 169 / **168** / 163 / 164 / - of 210 (80.5 / 80.0 / 77.6 / 78.1 %), overall
    /// 0.960 / 0.959 / 0.955 / 0.956, the other criteria unchanged. 10 keeps every criterion at
    /// 80 % or more.
    pub const PENDUBOT_LEVENBERG_MARQUARDT: f64 = 10.0;
    /// The acrobot's damping when it runs SQP-RTI
    /// ([`super::ControllerOptions::tuned_acrobot_rti`]; see [`PENDUBOT_LEVENBERG_MARQUARDT`]
    /// for why). Measured 2026-12-21, damping 0 / 3 / 10 / 30 / 100: competition (seeds 0-9)
    /// 0.6331 / 0.6770 / 0.6901 / 0.7143 / **0.7183**, (seeds 10-19) 0.6301 / - / - / 0.7209 /
    /// **0.7338**; its QPs' active-set iterations (`bench`, seed 0, 28 500 steps) p99 50 / 19 / 8 /
    /// 5 / **3**, p99.9 94 / 52 / 20 / 10 / **5**. Its full SQP, the tuned preset, stays undamped:
    /// 0.7508 against 0.7499 / 0.7465 / 0.7445 / 0.7420 (seeds 0-9), the damping only slowing
    /// its convergence within `nlp_max_iter` and the budget.
    pub const ACROBOT_RTI_LEVENBERG_MARQUARDT: f64 = 100.0;
    /// The pendubot's soft speed bound, rad/s (`velocity_max` and `velocity_max_final`), with
    /// the embedding cost. Measured 2026-12-21, competition (seeds 0-9 / 10-19): without delay
    /// compensation 30 against 50 rad/s 0.8054 / 0.8093 against 0.8103 / 0.8073 (40 rad/s:
    /// 0.7992, seeds 0-9, before the divergence change); with 10 ms of compensation and the
    /// delay estimation 0.7998 / 0.7899 against 0.7913 / 0.7908, robustness model inaccuracy
    /// (seed 0, full grid) 80.5 % against 81.4 %; with 25 ms of compensation, before the
    /// divergence change (seeds 0-9), 15 / 20 / 25 / 30 / 40 / 50 rad/s 0.558 / 0.697 / 0.761 /
    /// 0.759 / 0.741 / 0.765.
    pub const PENDUBOT_VELOCITY_MAX: f64 = 50.0;
    /// The acrobot's `delay_estimation`, s: the robustness benchmark's longest delay
    /// (`docs/protocols.md` §4). Robustness (seed 0, full grid): time delay 71.4 % -> 100 %,
    /// overall 0.901 -> 0.948, the other criteria unchanged; both competition stages' scores
    /// (seeds 0-9) unchanged to the last digit, since without a delay the estimate stays zero
    /// (`docs/estimator.md` §2).
    pub const ACROBOT_DELAY_ESTIMATION: f64 = 0.04;
    /// The acrobot's `parameter_estimation` (`docs/estimator.md` §6). Robustness (seed 0, full
    /// grid, 2026-12-21): model inaccuracy 155 -> 185 of 210 (73.8 -> 88.1 %), velocity noise
    /// and torque noise 100 %, torque response 95.2 -> 90.5 %, time delay 100 -> 95.2 %,
    /// perturbation 100 -> 88 %, overall 0.948 -> 0.936; competition (seeds 0-9) 0.75158 ->
    /// 0.75080.
    pub const ACROBOT_PARAMETER_ESTIMATION: bool = true;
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
    /// work; SQP-RTI scored 0.522 and 0.709 (undamped, see [`LEVENBERG_MARQUARDT`]).
    pub const NLP_MAX_ITER: u32 = 4;
    /// The acrobot's Levenberg-Marquardt regularisation of the Hessian's diagonal: it damps the
    /// Gauss-Newton steps of a swing-up (the tuned input weight `r` is only `1e-6`), above all
    /// the full steps of SQP-RTI, which the firmware runs. Real-system stage, seeds 0-9,
    /// 2026-12-21: SQP-RTI 0.5272 undamped, 0.6664 / 0.6884 / 0.6986 / 0.6964 / 0.6980 / 0.6961
    /// / 0.6960 / 0.6956 with 0.3 / 1 / 1.5 / 2 / 3 / 5 / 10 / 30; the SQP of
    /// [`NLP_MAX_ITER`] iterations 0.6955 undamped, 0.6974 with 3. From 400 random states
    /// (`tests/tests/closed_loop.rs`' recoveries) the damped SQP-RTI crossed the stage's limits
    /// in 8 runs (5 with 5), the SQP in none, damped or not: the host keeps SQP. The pendubot
    /// stays undamped (see [`super::ControllerOptions::hardware_pendubot`]).
    pub const LEVENBERG_MARQUARDT: f64 = 3.0;
}

/// `Err` naming `option` with the first of `values` outside `range`. Out of line: one copy for
/// the thirty checks of [`ControllerOptions::validate`] (they run once, when a controller is
/// built; inlined, they were 3.8 KB of the firmware's code).
#[inline(never)]
fn check_range<T: Real>(
    option: &'static str,
    values: &[T],
    range: Range,
) -> Result<(), OptionError> {
    match values.iter().find(|v| !range.contains(v.to_f64())) {
        None => Ok(()),
        Some(v) => Err(OptionError::OutOfRange {
            option,
            value: v.to_f64(),
            range,
        }),
    }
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
            use_lqr_for_terminal_cost: false,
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
            delay_estimation: T::ZERO,
            estimator: Estimator::None,
            disturbance_estimation: false,
            parameter_estimation: false,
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
    /// EKF (`tuned::ESTIMATOR`, `docs/estimator.md`), the delay estimated online
    /// (`tuned::ACROBOT_DELAY_ESTIMATION`) and the model's parameters identified online
    /// (`tuned::ACROBOT_PARAMETER_ESTIMATION`).
    pub fn tuned_acrobot() -> Self {
        let mut o = Self::acrobot();
        o.tuned_estimator();
        o.mpc_cycle_dt = T::lit(tuned::MPC_CYCLE_DT);
        o.prediction_horizon = T::lit(tuned::ACROBOT_HORIZON);
        o.solver_type = SolverType::Sqp;
        o.wrap_measurement = true;
        o.q = tuned::Q.map(T::lit);
        o.delay_estimation = T::lit(tuned::ACROBOT_DELAY_ESTIMATION);
        o.parameter_estimation = tuned::ACROBOT_PARAMETER_ESTIMATION;
        o
    }

    /// Our pendubot tuning: the submission with a solve every simulator step (500 Hz), the
    /// embedding cost (`tuned::PENDUBOT_WRAP_ANGLE`), lighter velocity weights, a heavier
    /// terminal cost, a 50 rad/s soft speed bound (`tuned::PENDUBOT_VELOCITY_MAX`), the EKF
    /// (`tuned::ESTIMATOR`, `docs/estimator.md`), 5 ms of delay compensation
    /// (`tuned::PENDUBOT_DELAY_COMPENSATION`), the delay estimated online
    /// (`tuned::PENDUBOT_DELAY_ESTIMATION`) and its SQP-RTI steps damped
    /// (`tuned::PENDUBOT_LEVENBERG_MARQUARDT`).
    pub fn tuned_pendubot() -> Self {
        let mut o = Self::pendubot();
        o.tuned_estimator();
        o.mpc_cycle_dt = T::lit(tuned::MPC_CYCLE_DT);
        o.wrap_angle = tuned::PENDUBOT_WRAP_ANGLE;
        o.wrap_measurement = true;
        o.q = tuned::Q.map(T::lit);
        o.q_final = tuned::PENDUBOT_Q_FINAL.map(T::lit);
        o.velocity_max = T::lit(tuned::PENDUBOT_VELOCITY_MAX);
        o.velocity_max_final = T::lit(tuned::PENDUBOT_VELOCITY_MAX);
        o.delay_compensation = T::lit(tuned::PENDUBOT_DELAY_COMPENSATION);
        o.delay_estimation = T::lit(tuned::PENDUBOT_DELAY_ESTIMATION);
        o.levenberg_marquardt = T::lit(tuned::PENDUBOT_LEVENBERG_MARQUARDT);
        o
    }

    /// Our acrobot tuning run as SQP-RTI (one Gauss-Newton iteration per call, what `bench`
    /// times), its full steps damped by `tuned::ACROBOT_RTI_LEVENBERG_MARQUARDT` (competition,
    /// seeds 0-9: 0.6331 undamped, 0.7183 damped; the tuned preset's full SQP 0.7508).
    pub fn tuned_acrobot_rti() -> Self {
        let mut o = Self::tuned_acrobot();
        o.solver_type = SolverType::SqpRti;
        o.levenberg_marquardt = T::lit(tuned::ACROBOT_RTI_LEVENBERG_MARQUARDT);
        o
    }

    /// What we would run on the real robot (`docs/protocols.md` §5), for the acrobot: the tuned
    /// acrobot with the robot's limits kept with margin (raw angles inside the `3.5 pi` window,
    /// soft speed bounds below the 20 rad/s check), in bounded time (SQP of at most
    /// `hardware::NLP_MAX_ITER` iterations within a 1.5 ms budget), its steps damped by
    /// `hardware::LEVENBERG_MARQUARDT`. The host predicts with model 1.0.
    pub fn hardware_acrobot() -> Self {
        let mut o = Self::hardware(Self::tuned_acrobot());
        o.levenberg_marquardt = T::lit(hardware::LEVENBERG_MARQUARDT);
        // No delay estimation: the stage's simulation has no delay (its scores are the same
        // with it, seeds 0-9), and on the M4F its 7 000 instructions per call leave the QP too
        // little of the 1.5 ms budget (`docs/estimator.md` §2).
        o.delay_estimation = T::ZERO;
        // No online identification: it was not measured on the real-system stage, whose
        // prediction model already is the robot's, and the firmware is built without it.
        o.parameter_estimation = false;
        o
    }

    /// What we would run on the real robot, for the pendubot (see
    /// [`hardware_acrobot`](Self::hardware_acrobot)), with SQP of at most
    /// `hardware::NLP_MAX_ITER` iterations within the budget (the firmware runs it as SQP-RTI).
    /// Undamped: with the acrobot's `hardware::LEVENBERG_MARQUARDT` its stage scored more
    /// (0.7432 against 0.7362; SQP-RTI 0.7348 against 0.7095) but it no longer came to rest
    /// upright: it circled about it by 0.1-0.35 rad, on the host and on the firmware (nor does
    /// it take the tuned preset's `tuned::PENDUBOT_LEVENBERG_MARQUARDT`).
    pub fn hardware_pendubot() -> Self {
        let mut o = Self::hardware(Self::tuned_pendubot());
        // The default noise model: with the tuned presets' the real-system stage scored 0.7340
        // against 0.7362 (seeds 0-9). No delay compensation or estimation: the stage's
        // simulation has no delay, and it was not measured there. The linear cost: the angle
        // window's target turns (`angle_limit`) act through it, the embedding cost ignores
        // turns.
        o.process_noise = noise::diagonal(noise::PROCESS);
        o.measurement_noise = noise::diagonal(noise::MEASUREMENT);
        o.delay_compensation = T::ZERO;
        o.delay_estimation = T::ZERO;
        o.wrap_angle = false;
        o.levenberg_marquardt = T::ZERO;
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
        let check_all = check_range::<T>;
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
        if self.solver_type == SolverType::Ddp && !cfg!(feature = "ddp") {
            // This build has no DDP solver.
            return Err(OptionError::Invalid("solver_type"));
        }
        if self.parameter_estimation && !cfg!(feature = "identification") {
            // This build has no online identification.
            return Err(OptionError::Invalid("parameter_estimation"));
        }
        if self.delay_estimation > T::ZERO && !cfg!(feature = "delay-estimation") {
            // This build has no online delay estimation.
            return Err(OptionError::Invalid("delay_estimation"));
        }
        if self.use_lqr_for_terminal_cost && !cfg!(feature = "lqr") {
            // This build has no Riccati iteration.
            return Err(OptionError::Invalid("use_lqr_for_terminal_cost"));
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
        check(
            "delay_estimation",
            self.delay_estimation,
            DELAY_COMPENSATION,
        )?;
        // Both delays are predicted over with the inputs of the same buffer.
        check(
            "delay_compensation + delay_estimation",
            self.delay_compensation + self.delay_estimation,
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
        def.set_x_ref(&self.x_target);
        def.stage_cost = if self.wrap_angle {
            cost_term::EMBEDDING
        } else {
            cost_term::LINEAR
        };
        def.terminal_cost = if self.use_energy_for_terminal_cost {
            cost_term::ENERGY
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
            for k in 0..N {
                def.lbu[k][i] = -limit;
                def.ubu[k][i] = limit;
            }
        }
        for i in 2..NX {
            for k in 0..N {
                def.lbx[k][i] = -self.velocity_max;
                def.ubx[k][i] = self.velocity_max;
            }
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
        assert_eq!((ocp.lbu[0][0], ocp.ubu[19][0]), (-6.0, 6.0));
        assert_eq!((ocp.lbx[1][2], ocp.ubx[19][3]), (-30.0, 30.0));
        assert!(ocp.lbx[1][0].is_infinite());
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

    /// DDP is an option only in a build that has it (feature `ddp`).
    #[test]
    fn ddp_is_refused_without_its_feature() {
        let mut o = Options::pendubot();
        o.solver_type = SolverType::Ddp;
        let expected = if cfg!(feature = "ddp") {
            Ok(())
        } else {
            Err(OptionError::Invalid("solver_type"))
        };
        assert_eq!(o.validate(), expected);
    }

    /// The LQR terminal cost is an option only in a build that has it (feature `lqr`).
    #[test]
    fn lqr_terminal_cost_is_refused_without_its_feature() {
        let mut o = Options::acrobot();
        o.use_lqr_for_terminal_cost = true;
        let expected = if cfg!(feature = "lqr") {
            Ok(())
        } else {
            Err(OptionError::Invalid("use_lqr_for_terminal_cost"))
        };
        assert_eq!(o.validate(), expected);
    }

    /// The online delay estimation is an option only in a build that has it (feature
    /// `delay-estimation`).
    #[test]
    fn delay_estimation_is_refused_without_its_feature() {
        let mut o = Options::pendubot();
        o.delay_estimation = Options::tuned_acrobot().delay_estimation;
        assert!(o.delay_estimation > 0.0);
        let expected = if cfg!(feature = "delay-estimation") {
            Ok(())
        } else {
            Err(OptionError::Invalid("delay_estimation"))
        };
        assert_eq!(o.validate(), expected);
    }

    #[test]
    fn any_positive_budget_is_valid() {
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
}
