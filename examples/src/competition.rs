//! The two stages of the 3rd AI Olympics: the simulation stage (`docs/protocols.md` §2: model 1.1,
//! 15 resets of 0.2 s by a stiff PID) and the real-system stage (the identified model 1.0 as the
//! plant, 10 resets of at least 1 s by a gentle PID, limit checks that start extra resets, safety
//! limits that end the run: §5). Score = uptime / 60 in both.

use crate::controller::Controller;
use crate::model::{Params, Robot, State, DT, MODEL_1_0, MODEL_1_1, TORQUE_LIMIT};
use crate::sim::{SimConfig, Simulator, StepRecord};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::collections::VecDeque;
use std::f64::consts::PI;

/// Length of a competition run (s).
pub const T_FINAL: f64 = 60.0;
/// Number of resets (disturbances) in a simulation-stage run.
pub const N_RESETS: usize = 15;
/// Reset `k` of the simulation stage starts at about `k` times this (s): `60 / (15 + 1)`.
pub const RESET_PERIOD: f64 = 3.75;
/// Half-width of the uniform jitter of each reset start (s), both stages.
pub const RESET_JITTER: f64 = 1.0;
/// Duration of one simulation-stage reset (s).
pub const RESET_DURATION: f64 = 0.2;
/// Proportional gain of the simulation-stage reset PID (N m / rad).
pub const RESET_KP: f64 = 10.0;
/// Integral gain of the simulation-stage reset PID (N m / (rad s)).
pub const RESET_KI: f64 = 0.1;
/// Derivative gain of the simulation-stage reset PID (N m s / rad).
pub const RESET_KD: f64 = 1.0;
/// Clip of the reset PID output (N m), both stages.
pub const RESET_PID_CLIP: f64 = 6.0;
/// The end effector counts as up above this fraction of `l1 + l2`.
pub const UPTIME_FRACTION: f64 = 0.9;
/// A swing-up is counted when the end effector rises above the threshold and stays there this long (s).
pub const SWINGUP_HOLD: f64 = 1.0;

/// Number of resets in a real-system-stage run.
pub const HARDWARE_N_RESETS: usize = 10;
/// Shortest real-system-stage reset (s).
pub const HARDWARE_RESET_DURATION: f64 = 1.0;
/// Proportional gain of the real-system-stage reset PID (N m / rad).
pub const HARDWARE_RESET_KP: f64 = 2.0;
/// Integral gain of the real-system-stage reset PID (N m / (rad s)).
pub const HARDWARE_RESET_KI: f64 = 0.0;
/// Derivative gain of the real-system-stage reset PID (N m s / rad).
pub const HARDWARE_RESET_KD: f64 = 0.3;
/// Limit of the position term of the real-system-stage reset PID, per joint (N m).
pub const HARDWARE_RESET_POSITION_LIMIT: f64 = 3.0;
/// The real-system stage's limit checks: beyond these a reset starts at once.
pub const HARDWARE_LIMITS: Limits = Limits {
    angle: 3.5 * PI,
    velocity: 20.0,
};
/// A reset of the real-system stage ends only once this many calls in a row saw no violation.
pub const HARDWARE_CLEAN_CALLS: usize = 10;
/// The robot's safety limits: beyond these the run ends.
pub const HARDWARE_SAFETY: Limits = Limits {
    angle: 4.0 * PI,
    velocity: 25.0,
};

/// Number of whole simulator steps in `duration`.
pub fn steps_in(duration: f64) -> usize {
    (duration / DT).round() as usize
}

/// Which competition stage.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// The simulation stage: model 1.1, 15 resets of 0.2 s, no limits.
    #[default]
    Sim,
    /// The real-system stage (`docs/protocols.md` §5): model 1.0 plant, 10 resets of 1 s or more, limit checks, safety stops.
    Hardware,
}

impl Stage {
    /// The stage's rules.
    pub fn rules(self) -> StageRules {
        match self {
            Stage::Sim => StageRules {
                stage: self,
                plant: MODEL_1_1,
                resets: N_RESETS,
                reset_steps: steps_in(RESET_DURATION),
                pid: PidGains {
                    kp: RESET_KP,
                    ki: RESET_KI,
                    kd: RESET_KD,
                    position_limit: f64::INFINITY,
                },
                limits: None,
                clean_calls: 0,
                safety: None,
            },
            Stage::Hardware => StageRules {
                stage: self,
                plant: MODEL_1_0,
                resets: HARDWARE_N_RESETS,
                reset_steps: steps_in(HARDWARE_RESET_DURATION),
                pid: PidGains {
                    kp: HARDWARE_RESET_KP,
                    ki: HARDWARE_RESET_KI,
                    kd: HARDWARE_RESET_KD,
                    position_limit: HARDWARE_RESET_POSITION_LIMIT,
                },
                limits: Some(HARDWARE_LIMITS),
                clean_calls: HARDWARE_CLEAN_CALLS,
                safety: Some(HARDWARE_SAFETY),
            },
        }
    }

    /// Lower-case name, as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Sim => "sim",
            Stage::Hardware => "hardware",
        }
    }
}

/// Bounds on the raw (unwrapped) joint angles and the joint speeds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Limits {
    /// Largest `|q1|`, `|q2|` (rad).
    pub angle: f64,
    /// Largest `|dq1|`, `|dq2|` (rad/s).
    pub velocity: f64,
}

impl Limits {
    /// Whether `x` is outside the limits (a non-finite state is).
    pub fn violated(&self, x: &State) -> bool {
        !(x[0].abs() <= self.angle
            && x[1].abs() <= self.angle
            && x[2].abs() <= self.velocity
            && x[3].abs() <= self.velocity)
    }
}

/// Gains of a reset PID.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PidGains {
    /// Proportional gain (N m / rad).
    pub kp: f64,
    /// Integral gain (N m / (rad s)).
    pub ki: f64,
    /// Derivative gain (N m s / rad).
    pub kd: f64,
    /// Limit of the proportional term per joint (N m); infinite when unlimited.
    pub position_limit: f64,
}

/// What a stage consists of.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct StageRules {
    /// The stage.
    pub stage: Stage,
    /// The plant's parameters.
    pub plant: Params,
    /// Number of scheduled resets; reset `k` starts at about `k T / (resets + 1)`.
    pub resets: usize,
    /// Shortest reset, in simulator steps.
    pub reset_steps: usize,
    /// The reset PID.
    pub pid: PidGains,
    /// Limit checks on the measurement that start an extra reset.
    pub limits: Option<Limits>,
    /// A reset ends only after this many calls in a row without a violation.
    pub clean_calls: usize,
    /// Safety limits that end the run.
    pub safety: Option<Limits>,
}

impl StageRules {
    /// The stage's plant: torque accepted on both joints up to 6 N m (the resets need it), ideal
    /// sensors.
    pub fn sim_config(&self) -> SimConfig {
        SimConfig::new(self.plant, [TORQUE_LIMIT; 2])
    }

    /// The schedule of `seed`: reset `k` at `k T / (resets + 1) +- U(1) s`, toward a target
    /// uniform in `[-pi, pi)^2`, start snapped to the step grid.
    pub fn schedule(&self, seed: u64) -> Schedule {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let period = T_FINAL / (self.resets + 1) as f64;
        let resets = (1..=self.resets)
            .map(|k| {
                let start = period * k as f64 + rng.gen_range(-RESET_JITTER..RESET_JITTER);
                let target = random_target(&mut rng);
                ResetEvent {
                    start_step: steps_in(start),
                    steps: self.reset_steps,
                    target,
                    cause: ResetCause::Scheduled,
                }
            })
            .collect();
        Schedule { resets }
    }
}

fn random_target(rng: &mut ChaCha8Rng) -> [f64; 2] {
    [rng.gen_range(-PI..PI), rng.gen_range(-PI..PI)]
}

/// Why a reset happened.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ResetCause {
    /// One of the stage's scheduled resets.
    Scheduled,
    /// A limit check failed (real-system stage).
    Violation,
}

/// One reset of the protocol.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ResetEvent {
    /// Index of the first step of the reset (start time = `start_step * dt`).
    pub start_step: usize,
    /// Number of steps the reset lasts (in a schedule: at least).
    pub steps: usize,
    /// Target `(q1, q2)` of the reset PID (rad).
    pub target: [f64; 2],
    /// Why it happened.
    pub cause: ResetCause,
}

impl ResetEvent {
    /// Start time (s).
    pub fn start(&self) -> f64 {
        self.start_step as f64 * DT
    }
    /// End time (s).
    pub fn end(&self) -> f64 {
        (self.start_step + self.steps) as f64 * DT
    }
    /// Whether step `k` belongs to this reset.
    pub fn contains(&self, k: usize) -> bool {
        k >= self.start_step && k < self.start_step + self.steps
    }
}

/// The resets of one run, in time order.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Schedule {
    /// The resets.
    pub resets: Vec<ResetEvent>,
}

impl Schedule {
    /// No resets (a plain swing-up run).
    pub fn none() -> Self {
        Schedule::default()
    }

    /// The simulation stage's schedule for `seed`: reset `k` = 1..15 at `3.75 k +- U(1) s`,
    /// 0.2 s long.
    pub fn random(seed: u64) -> Self {
        Stage::Sim.rules().schedule(seed)
    }

    /// The reset that step `k` belongs to, if any.
    pub fn active(&self, k: usize) -> Option<&ResetEvent> {
        self.resets.iter().find(|r| r.contains(k))
    }
}

/// The reset routine: PID on both joints toward a target, plus gravity compensation, clipped.
#[derive(Clone, Debug)]
pub struct ResetPid {
    params: Params,
    gains: PidGains,
    target: [f64; 2],
    integral: [f64; 2],
}

impl ResetPid {
    /// The simulation stage's PID toward `target` with its integrator at zero.
    pub fn new(params: Params, target: [f64; 2]) -> Self {
        Self::with_gains(params, Stage::Sim.rules().pid, target)
    }

    /// A PID with `gains` toward `target` with its integrator at zero.
    pub fn with_gains(params: Params, gains: PidGains, target: [f64; 2]) -> Self {
        ResetPid {
            params,
            gains,
            target,
            integral: [0.0; 2],
        }
    }

    /// Torque for state `x` (angles not wrapped); advances the integrator by one step.
    ///
    /// Simulation stage (unlimited position term): the PID output is clipped, then gravity is
    /// compensated (the plant clips the sum). Real-system stage: the position term is limited,
    /// gravity compensated, and the sum clipped.
    pub fn torque(&mut self, x: &State) -> [f64; 2] {
        let g = self.params.gravity(x[0], x[1]);
        let k = self.gains;
        [0, 1].map(|j| {
            let e = self.target[j] - x[j];
            self.integral[j] += e * DT;
            let p = (k.kp * e).clamp(-k.position_limit, k.position_limit);
            let pid = p + k.ki * self.integral[j] - k.kd * x[2 + j];
            if k.position_limit.is_finite() {
                (pid - g[j]).clamp(-RESET_PID_CLIP, RESET_PID_CLIP)
            } else {
                pid.clamp(-RESET_PID_CLIP, RESET_PID_CLIP) - g[j]
            }
        })
    }
}

/// The stage's referee: decides at each step whether a reset drives the plant, starts the
/// scheduled and the violation resets, ends them, and records what happened.
#[derive(Clone, Debug)]
pub struct Referee {
    rules: StageRules,
    upcoming: VecDeque<ResetEvent>,
    active: Option<(ResetEvent, ResetPid, usize)>,
    last_start: usize,
    extra_targets: ChaCha8Rng,
    /// The resets that happened, with their actual lengths.
    pub done: Vec<ResetEvent>,
    /// Calls whose measurement broke the limit checks.
    pub violating_calls: usize,
}

impl Referee {
    /// A referee for `rules` with the scheduled resets of `schedule`; the targets of violation
    /// resets are drawn from a stream of `seed`.
    pub fn new(rules: StageRules, schedule: &Schedule, seed: u64) -> Self {
        let mut extra_targets = ChaCha8Rng::seed_from_u64(seed);
        extra_targets.set_stream(1);
        Referee {
            rules,
            upcoming: schedule.resets.iter().copied().collect(),
            active: None,
            last_start: 0,
            extra_targets,
            done: vec![],
            violating_calls: 0,
        }
    }

    /// The resets still to come (their start steps move after a violation reset).
    pub fn upcoming(&self) -> impl Iterator<Item = &ResetEvent> {
        self.upcoming.iter()
    }

    /// Whether a reset drives the plant now.
    pub fn in_reset(&self) -> bool {
        self.active.is_some()
    }

    /// Step `k` with the measurement `x_meas` and the plant state `x`: the reset torque if a
    /// reset drives this step, `None` if the controller does.
    pub fn referee(&mut self, k: usize, x_meas: &State, x: &State) -> Option<[f64; 2]> {
        let violated = self.rules.limits.is_some_and(|l| l.violated(x_meas));
        self.violating_calls += violated as usize;
        if let Some((event, _, clean)) = self.active.as_mut() {
            *clean = if violated { 0 } else { *clean + 1 };
            if k - event.start_step >= event.steps.max(1) && *clean >= self.rules.clean_calls {
                let mut ended = *event;
                ended.steps = k - event.start_step;
                self.done.push(ended);
                self.active = None;
            }
        }
        if self.active.is_none() {
            let event = if violated {
                // An extra reset now; the later ones move by the time since the previous one.
                let shift = k - self.last_start;
                for r in self.upcoming.iter_mut() {
                    r.start_step += shift;
                }
                Some(ResetEvent {
                    start_step: k,
                    steps: self.rules.reset_steps,
                    target: random_target(&mut self.extra_targets),
                    cause: ResetCause::Violation,
                })
            } else if self.upcoming.front().is_some_and(|r| r.start_step <= k) {
                self.upcoming
                    .pop_front()
                    .map(|r| ResetEvent { start_step: k, ..r })
            } else {
                None
            };
            if let Some(e) = event {
                let pid = ResetPid::with_gains(self.rules.plant, self.rules.pid, e.target);
                self.last_start = k;
                self.active = Some((e, pid, usize::from(!violated)));
            }
        }
        self.active.as_mut().map(|(_, pid, _)| pid.torque(x))
    }

    /// The resets that happened by step `k` (an unfinished one cut at `k`).
    pub fn finish(mut self, k: usize) -> Vec<ResetEvent> {
        if let Some((mut e, _, _)) = self.active.take() {
            e.steps = k - e.start_step;
            self.done.push(e);
        }
        self.done
    }
}

/// A recorded run, one entry per simulator step (the state before the step).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trajectory {
    /// Time (s).
    pub t: Vec<f64>,
    /// True state.
    pub x: Vec<State>,
    /// Measured state.
    pub x_meas: Vec<State>,
    /// Commanded torque (the controller's, or the reset PID's during a reset) (N m).
    pub u_cmd: Vec<[f64; 2]>,
    /// Torque applied to the plant (N m).
    pub u_applied: Vec<[f64; 2]>,
    /// End-effector height (m).
    pub ee_height: Vec<f64>,
}

impl Trajectory {
    fn push(&mut self, r: &StepRecord, params: &Params) {
        self.t.push(r.t);
        self.x.push(r.x);
        self.x_meas.push(r.x_meas);
        self.u_cmd.push(r.u_cmd);
        self.u_applied.push(r.u_applied);
        self.ee_height.push(params.ee_height(&r.x));
    }

    /// Write as CSV with RealAIGym's columns `time,pos_meas1,pos_meas2,vel_meas1,vel_meas2,tau_con1,tau_con2`.
    pub fn write_csv<W: std::io::Write>(&self, mut w: W) -> std::io::Result<()> {
        writeln!(
            w,
            "time,pos_meas1,pos_meas2,vel_meas1,vel_meas2,tau_con1,tau_con2"
        )?;
        for k in 0..self.t.len() {
            let (m, u) = (self.x_meas[k], self.u_cmd[k]);
            writeln!(
                w,
                "{},{},{},{},{},{},{}",
                self.t[k], m[0], m[1], m[2], m[3], u[0], u[1]
            )?;
        }
        // A buffered writer's last error shows only here.
        w.flush()
    }
}

/// Where and why a run was ended by the safety limits.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SafetyStop {
    /// Time of the stop (s).
    pub t: f64,
    /// The measured state beyond the limits.
    pub x: State,
}

/// Result of a run.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// Robot driven.
    pub robot: Robot,
    /// The stage's rules.
    pub stage: Stage,
    /// Length of the run (s) (the nominal length, even when a safety stop ended it early).
    pub t_final: f64,
    /// Time with the end effector above the threshold (s).
    pub uptime_s: f64,
    /// `uptime_s / t_final`.
    pub score: f64,
    /// Number of swing-ups (rises above the threshold held at least [`SWINGUP_HOLD`]).
    pub swingups: usize,
    /// Number of controller calls.
    pub controller_calls: usize,
    /// Largest torque the controller commanded on the passive joint (must be 0 under the rules) (N m).
    pub max_passive_torque: f64,
    /// Resets started by a limit violation.
    pub violation_resets: usize,
    /// Calls whose measurement broke the limit checks.
    pub violating_calls: usize,
    /// The safety stop that ended the run, if any.
    pub safety_stop: Option<SafetyStop>,
    /// Largest `|q|` and `|dq|` measured while the controller drove.
    pub max_controlled: [f64; 2],
    /// The resets that happened.
    pub schedule: Schedule,
    /// The recorded trajectory.
    pub trajectory: Trajectory,
}

impl RunResult {
    /// Time (s) from which the end effector stays above the threshold until the end of the run,
    /// or `None` if it is not up at the end or the run diverged.
    pub fn held_up_from(&self) -> Option<f64> {
        if self.diverged() {
            return None;
        }
        let thr = UPTIME_FRACTION * MODEL_1_1.upright_height();
        let h = &self.trajectory.ee_height;
        // A NaN height is not up.
        let down = |v: &f64| v.is_nan() || *v <= thr;
        if h.last().is_none_or(down) {
            return None;
        }
        let first = h.iter().rposition(down).map_or(0, |i| i + 1);
        Some(self.trajectory.t[first])
    }

    /// Whether the recorded state became non-finite (the simulation diverged).
    pub fn diverged(&self) -> bool {
        self.trajectory
            .x
            .iter()
            .any(|x| x.iter().any(|v| !v.is_finite()))
    }
}

/// Uptime (s) of a sampled end-effector height: samples above `threshold`, times `dt`.
pub fn uptime(heights: &[f64], threshold: f64, dt: f64) -> f64 {
    heights.iter().filter(|h| **h > threshold).count() as f64 * dt
}

/// Rises above `threshold` that then stay above for at least `hold_steps` samples.
pub fn count_swingups(heights: &[f64], threshold: f64, hold_steps: usize) -> usize {
    let mut count = 0;
    let mut run = 0usize;
    for h in heights {
        if *h > threshold {
            run += 1;
            if run == hold_steps.max(1) {
                count += 1;
            }
        } else {
            run = 0;
        }
    }
    count
}

/// The simulation-stage plant: model 1.1, torque accepted on both joints up to 6 N m, ideal
/// sensors.
pub fn competition_sim_config() -> SimConfig {
    Stage::Sim.rules().sim_config()
}

/// Run `controller` on `cfg` from `x0` for `t_final` seconds with the simulation stage's rules
/// and the resets of `schedule`.
pub fn run(
    controller: &mut dyn Controller,
    robot: Robot,
    cfg: SimConfig,
    x0: State,
    t_final: f64,
    schedule: &Schedule,
    noise_seed: u64,
) -> RunResult {
    run_stage(
        controller,
        robot,
        &Stage::Sim.rules(),
        cfg,
        x0,
        t_final,
        schedule,
        noise_seed,
    )
}

/// Run `controller` on `cfg` from `x0` for `t_final` seconds under `rules`, with the scheduled
/// resets of `schedule`.
///
/// During a reset the controller is not called; its next call simply comes later.
#[allow(clippy::too_many_arguments)]
pub fn run_stage(
    controller: &mut dyn Controller,
    robot: Robot,
    rules: &StageRules,
    cfg: SimConfig,
    x0: State,
    t_final: f64,
    schedule: &Schedule,
    noise_seed: u64,
) -> RunResult {
    let params = cfg.params;
    let threshold = UPTIME_FRACTION * params.upright_height();
    let mut sim = Simulator::new(cfg, x0, noise_seed);
    let n = steps_in(t_final);
    let mut traj = Trajectory::default();
    let mut referee = Referee::new(*rules, schedule, noise_seed);
    let mut calls = 0;
    let mut max_passive: f64 = 0.0;
    let mut max_controlled = [0.0f64; 2];
    let mut safety_stop = None;
    let mut k_end = n;
    for k in 0..n {
        let x_meas = sim.measure();
        if rules.safety.is_some_and(|s| s.violated(&x_meas)) {
            safety_stop = Some(SafetyStop {
                t: sim.time(),
                x: x_meas,
            });
            k_end = k;
            break;
        }
        let rec = match referee.referee(k, &x_meas, &sim.state()) {
            Some(u) => sim.step_measured(x_meas, u),
            None => {
                calls += 1;
                let r = sim.step_controlled(x_meas, controller);
                max_passive = max_passive.max(r.u_cmd[robot.passive_joint()].abs());
                max_controlled[0] = max_controlled[0].max(x_meas[0].abs()).max(x_meas[1].abs());
                max_controlled[1] = max_controlled[1].max(x_meas[2].abs()).max(x_meas[3].abs());
                r
            }
        };
        traj.push(&rec, &params);
    }
    let violating_calls = referee.violating_calls;
    let resets = referee.finish(k_end);
    let up = uptime(&traj.ee_height, threshold, DT);
    RunResult {
        robot,
        stage: rules.stage,
        t_final,
        uptime_s: up,
        score: up / t_final,
        swingups: count_swingups(&traj.ee_height, threshold, steps_in(SWINGUP_HOLD)),
        controller_calls: calls,
        max_passive_torque: max_passive,
        violation_resets: resets
            .iter()
            .filter(|r| r.cause == ResetCause::Violation)
            .count(),
        violating_calls,
        safety_stop,
        max_controlled,
        schedule: Schedule { resets },
        trajectory: traj,
    }
}

/// The competition for `seed` on the simulation stage.
pub fn compete(controller: &mut dyn Controller, robot: Robot, seed: u64) -> RunResult {
    compete_stage(controller, robot, Stage::Sim, seed)
}

/// The competition for `seed` on `stage`: 60 s from hanging down at rest with the seed's reset
/// schedule.
pub fn compete_stage(
    controller: &mut dyn Controller,
    robot: Robot,
    stage: Stage,
    seed: u64,
) -> RunResult {
    controller.reset();
    let rules = stage.rules();
    run_stage(
        controller,
        robot,
        &rules,
        rules.sim_config(),
        [0.0; 4],
        T_FINAL,
        &rules.schedule(seed),
        seed,
    )
}

/// One swing-up run on the simulation stage's plant.
pub fn swingup(
    controller: &mut dyn Controller,
    robot: Robot,
    x0: State,
    t_final: f64,
) -> RunResult {
    swingup_stage(controller, robot, Stage::Sim, x0, t_final)
}

/// One swing-up run without scheduled resets on `stage`'s plant, under its limit checks and
/// safety limits.
pub fn swingup_stage(
    controller: &mut dyn Controller,
    robot: Robot,
    stage: Stage,
    x0: State,
    t_final: f64,
) -> RunResult {
    controller.reset();
    let rules = stage.rules();
    run_stage(
        controller,
        robot,
        &rules,
        rules.sim_config(),
        x0,
        t_final,
        &Schedule::none(),
        0,
    )
}

/// Largest joint-1 speed of a random recovery start (rad/s): what a simulation-stage reset hands
/// back at most.
pub const RECOVERY_SPEED_1: f64 = 15.0;
/// Largest joint-2 speed of a random recovery start (rad/s).
pub const RECOVERY_SPEED_2: f64 = 7.0;
/// The random recovery starts of seed `seed` for the simulation stage: any angles, speeds up to
/// [`RECOVERY_SPEED_1`] / [`RECOVERY_SPEED_2`].
pub fn recovery_starts(count: usize, seed: u64) -> Vec<State> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| {
            [
                rng.gen_range(-PI..PI),
                rng.gen_range(-PI..PI),
                rng.gen_range(-RECOVERY_SPEED_1..RECOVERY_SPEED_1),
                rng.gen_range(-RECOVERY_SPEED_2..RECOVERY_SPEED_2),
            ]
        })
        .collect()
}

/// The random recovery starts of seed `seed` for `stage`: on the simulation stage those of
/// [`recovery_starts`]; on the real-system stage the states its resets hand over: from each of
/// those, the stage's reset PID drives its plant toward a random target for the shortest reset.
pub fn recovery_starts_for(stage: Stage, count: usize, seed: u64) -> Vec<State> {
    let starts = recovery_starts(count, seed);
    if stage == Stage::Sim {
        return starts;
    }
    let rules = stage.rules();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(2);
    starts
        .into_iter()
        .map(|x0| {
            let mut sim = Simulator::new(rules.sim_config(), x0, 0);
            let mut pid = ResetPid::with_gains(rules.plant, rules.pid, random_target(&mut rng));
            for _ in 0..rules.reset_steps {
                let u = pid.torque(&sim.state());
                sim.step_with(u);
            }
            sim.state()
        })
        .collect()
}

/// For each start, the run from it on `stage`'s plant without scheduled resets (under its limit
/// checks), `t_final` long. [`RunResult::held_up_from`] tells whether and when it recovered.
pub fn recoveries(
    controller: &mut dyn Controller,
    robot: Robot,
    stage: Stage,
    starts: &[State],
    t_final: f64,
) -> Vec<RunResult> {
    starts
        .iter()
        .map(|x0| {
            let mut run = swingup_stage(controller, robot, stage, *x0, t_final);
            // Only the heights are needed to tell the recovery time.
            run.trajectory.x = vec![];
            run.trajectory.x_meas = vec![];
            run
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::{PdConfig, PdStabiliser, ZeroController};

    #[test]
    fn reset_schedule_follows_the_protocol() {
        let s = Schedule::random(0);
        assert_eq!(s.resets.len(), 15);
        for (i, r) in s.resets.iter().enumerate() {
            let nominal = 3.75 * (i + 1) as f64;
            assert!(
                (r.start() - nominal).abs() <= 1.0 + DT / 2.0,
                "{}",
                r.start()
            );
            assert_eq!(r.steps, 100);
            assert!((r.end() - r.start() - 0.2).abs() < 1e-12);
            for q in r.target {
                assert!((-PI..PI).contains(&q));
            }
        }
        // Resets never overlap (starts 3.75 s apart, jitter +-1 s) and end before 60 s.
        for w in s.resets.windows(2) {
            assert!(w[0].start_step + w[0].steps < w[1].start_step);
        }
        assert!(s.resets[14].end() < T_FINAL);
        // Deterministic per seed, different across seeds.
        assert_eq!(s, Schedule::random(0));
        assert_ne!(s, Schedule::random(1));
        // The jitter actually spreads over +-1 s across seeds.
        let offsets: Vec<f64> = (0..50)
            .flat_map(|seed| Schedule::random(seed).resets)
            .enumerate()
            .map(|(i, r)| r.start() - 3.75 * ((i % 15) + 1) as f64)
            .collect();
        let lo = offsets.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = offsets.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        assert!(lo < -0.9 && hi > 0.9, "{lo} {hi}");
    }

    /// Records call times.
    struct Clock(Vec<f64>);
    impl Controller for Clock {
        fn name(&self) -> String {
            "clock".into()
        }
        fn control(&mut self, _x: &State, t: f64) -> [f64; 2] {
            self.0.push(t);
            [0.0; 2]
        }
        fn reset(&mut self) {
            self.0.clear();
        }
    }

    #[test]
    fn zero_controller_hanging_scores_zero_and_is_not_called_during_resets() {
        // Resets toward the hanging position keep the pendulum at rest hanging down: G(0) = 0, error 0.
        let mut s = Schedule::random(3);
        for r in &mut s.resets {
            r.target = [0.0, 0.0];
        }
        let mut c = Clock(vec![]);
        let res = run(
            &mut c,
            Robot::Pendubot,
            competition_sim_config(),
            [0.0; 4],
            T_FINAL,
            &s,
            0,
        );
        assert_eq!(res.score, 0.0);
        assert_eq!(res.swingups, 0);
        assert_eq!(res.held_up_from(), None);
        // 60 s / 0.002 s = 30000 steps, 15 resets of 100 steps each are not the controller's.
        assert_eq!(res.controller_calls, 30000 - 15 * 100);
        assert_eq!(c.0.len(), 28500);
        // The time jumps by 0.2 s + one step over each reset.
        let r = s.resets[0];
        let before =
            c.0.iter()
                .position(|t| (*t - (r.start() - DT)).abs() < 1e-9);
        let i = before.unwrap();
        assert!((c.0[i + 1] - c.0[i] - (0.2 + DT)).abs() < 1e-9);
        assert_eq!(res.trajectory.t.len(), 30000);
    }

    #[test]
    fn held_upright_through_upright_resets_scores_one() {
        let mut s = Schedule::random(5);
        for r in &mut s.resets {
            r.target = [PI, 0.0];
        }
        let mut pd = PdStabiliser::new(MODEL_1_1, PdConfig::default()).unwrap();
        let res = run(
            &mut pd,
            Robot::Acrobot,
            competition_sim_config(),
            [PI, 0.0, 0.0, 0.0],
            T_FINAL,
            &s,
            0,
        );
        // Every one of the 30000 samples is up: uptime 60 s, score 1, a single swing-up (the start).
        assert!((res.uptime_s - 60.0).abs() < 1e-9);
        assert!((res.score - 1.0).abs() < 1e-12);
        assert_eq!(res.swingups, 1);
        assert!(res.max_passive_torque < 1e-9);
        assert_eq!(res.held_up_from(), Some(0.0));
    }

    fn hardware_referee(starts: &[usize]) -> Referee {
        let rules = Stage::Hardware.rules();
        let resets = starts
            .iter()
            .map(|&start_step| ResetEvent {
                start_step,
                steps: rules.reset_steps,
                target: [0.0, 0.0],
                cause: ResetCause::Scheduled,
            })
            .collect();
        Referee::new(rules, &Schedule { resets }, 0)
    }

    const CALM: State = [PI, 0.0, 0.0, 0.0];
    const TOO_FAST: State = [PI, 0.0, 20.5, 0.0];
    const WOUND_UP: State = [3.6 * PI, 0.0, 0.0, 0.0];

    #[test]
    fn hardware_schedule_has_ten_resets_of_a_second_at_60k_over_11() {
        let rules = Stage::Hardware.rules();
        assert_eq!(rules.plant, MODEL_1_0);
        let s = rules.schedule(3);
        assert_eq!(s.resets.len(), 10);
        for (i, r) in s.resets.iter().enumerate() {
            let nominal = 60.0 * (i + 1) as f64 / 11.0;
            assert!(
                (r.start() - nominal).abs() <= 1.0 + DT / 2.0,
                "{}",
                r.start()
            );
            assert_eq!(r.steps, 500);
        }
        // The simulation stage's schedule is unchanged by the generalisation: 3.75 k.
        assert_eq!(Stage::Sim.rules().schedule(3), Schedule::random(3));
    }

    #[test]
    fn a_violation_inserts_a_reset_and_moves_the_later_ones() {
        let mut r = hardware_referee(&[1000, 3000]);
        for k in 0..400 {
            assert_eq!(r.referee(k, &CALM, &CALM), None, "step {k}");
        }
        // A speed over 20 rad/s at step 400: a reset at once, the later ones 400 steps later.
        assert!(r.referee(400, &TOO_FAST, &TOO_FAST).is_some());
        assert!(r.in_reset());
        let later: Vec<usize> = r.upcoming().map(|e| e.start_step).collect();
        assert_eq!(later, vec![1400, 3400]);
        // It lasts the 1 s minimum once the violations stop (500 steps), then the controller.
        for k in 401..900 {
            assert!(r.referee(k, &CALM, &CALM).is_some(), "step {k}");
        }
        assert_eq!(r.referee(900, &CALM, &CALM), None);
        assert_eq!(r.done.len(), 1);
        assert_eq!(r.done[0].cause, ResetCause::Violation);
        assert_eq!((r.done[0].start_step, r.done[0].steps), (400, 500));
        // A wound-up angle (beyond 3.5 pi) at step 1000 moves the rest again, by 1000 - 400.
        assert!(r.referee(1000, &WOUND_UP, &WOUND_UP).is_some());
        let later: Vec<usize> = r.upcoming().map(|e| e.start_step).collect();
        assert_eq!(later, vec![2000, 4000]);
        assert_eq!(r.violating_calls, 2);
    }

    #[test]
    fn a_reset_lasts_until_the_violations_stop() {
        let mut r = hardware_referee(&[100]);
        for k in 0..100 {
            assert_eq!(r.referee(k, &CALM, &CALM), None);
        }
        // The scheduled reset starts on time; the state then turns too fast for the rest of its
        // 1 s minimum and beyond.
        assert!(r.referee(100, &CALM, &CALM).is_some());
        for k in 101..700 {
            assert!(r.referee(k, &TOO_FAST, &TOO_FAST).is_some(), "step {k}");
        }
        // Now calm: the reset needs 10 calls in a row without a violation, then it ends.
        for k in 700..709 {
            assert!(r.referee(k, &CALM, &CALM).is_some(), "step {k}");
        }
        assert_eq!(r.referee(709, &CALM, &CALM), None);
        assert_eq!(r.done.len(), 1);
        assert_eq!(r.done[0].cause, ResetCause::Scheduled);
        assert_eq!((r.done[0].start_step, r.done[0].steps), (100, 609));
        // Violations inside a reset start no other reset.
        assert_eq!(r.upcoming().count(), 0);
    }

    #[test]
    fn hardware_reset_pid_limits_its_position_term_and_clips() {
        let rules = Stage::Hardware.rules();
        let x = [0.0, 0.0, 1.0, -2.0];
        let mut pid = ResetPid::with_gains(MODEL_1_0, rules.pid, [3.0, -3.0]);
        // Hanging at rest: G = 0; kp e = +-6 is limited to +-3; D = -0.3 dq.
        let u = pid.torque(&x);
        assert!((u[0] - (3.0 - 0.3)).abs() < 1e-12, "{u:?}");
        assert!((u[1] - (-3.0 + 0.6)).abs() < 1e-12, "{u:?}");
        // Gravity compensation is added before the 6 N m clip.
        let x = [PI / 2.0, 0.0, -20.0, 0.0];
        let mut pid = ResetPid::with_gains(MODEL_1_0, rules.pid, [3.0, 0.0]);
        let g = MODEL_1_0.gravity(x[0], x[1]);
        let u = pid.torque(&x);
        assert_eq!(u[0], 6.0);
        assert!((u[1] - (-g[1]).clamp(-6.0, 6.0)).abs() < 1e-12);
    }

    #[test]
    fn the_safety_limits_end_the_run() {
        let mut c = ZeroController;
        let r = swingup_stage(
            &mut c,
            Robot::Pendubot,
            Stage::Hardware,
            [4.1 * PI, 0.0, 0.0, 0.0],
            2.0,
        );
        let stop = r.safety_stop.expect("a safety stop");
        assert_eq!(stop.t, 0.0);
        assert_eq!(r.trajectory.t.len(), 0);
        assert_eq!(r.score, 0.0);
        // Within the safety limits but beyond the limit checks: a violation reset instead, and the
        // PID winds the angle back without a safety stop.
        let r = swingup_stage(
            &mut c,
            Robot::Pendubot,
            Stage::Hardware,
            [3.7 * PI, 0.0, 0.0, 0.0],
            4.0,
        );
        assert_eq!(r.safety_stop, None);
        assert_eq!(r.violation_resets, 1);
        assert_eq!(r.schedule.resets[0].start_step, 0);
        assert!(r.trajectory.x.last().unwrap()[0].abs() < 3.5 * PI);
        assert!(r.controller_calls > 0);
        // The simulation stage has no limits.
        let r = swingup_stage(
            &mut c,
            Robot::Pendubot,
            Stage::Sim,
            [4.1 * PI, 0.0, 0.0, 0.0],
            0.1,
        );
        assert_eq!((r.safety_stop, r.violation_resets), (None, 0));
    }

    #[test]
    fn hardware_recovery_starts_are_what_its_resets_hand_over() {
        let sim = recovery_starts_for(Stage::Sim, 50, 7);
        assert_eq!(sim, recovery_starts(50, 7));
        let hw = recovery_starts_for(Stage::Hardware, 50, 7);
        assert_eq!(hw.len(), 50);
        let fastest = |s: &[State]| {
            s.iter()
                .map(|x| x[2].abs().max(x[3].abs()))
                .fold(0.0, f64::max)
        };
        // The gentle PID brakes the sim-stage starts (up to 15 rad/s) within its second.
        assert!(fastest(&sim) > 13.0);
        assert!(fastest(&hw) < 12.0, "{}", fastest(&hw));
        assert!(hw.iter().all(|x| !HARDWARE_LIMITS.violated(x)));
    }

    #[test]
    fn scoring_arithmetic() {
        let h = [0.0, 0.46, 0.46, 0.1, 0.5, 0.5, 0.5, 0.44, 0.451];
        assert!((uptime(&h, 0.45, 0.5) - 3.0).abs() < 1e-12);
        assert_eq!(count_swingups(&h, 0.45, 2), 2);
        assert_eq!(count_swingups(&h, 0.45, 3), 1);
        // Non-finite heights are never up.
        let h = [0.5, f64::NAN, f64::NAN, 0.5, f64::NAN];
        assert!((uptime(&h, 0.45, 1.0) - 2.0).abs() < 1e-12);
        assert_eq!(count_swingups(&h, 0.45, 2), 0);
    }

    #[test]
    fn a_diverged_run_is_never_held_up() {
        let mut pd = PdStabiliser::new(MODEL_1_1, PdConfig::default()).unwrap();
        let mut r = swingup(&mut pd, Robot::Acrobot, [PI, 0.0, 0.0, 0.0], 0.1);
        assert_eq!(r.held_up_from(), Some(0.0));
        assert!(!r.diverged());
        // NaN from some step on: the heights are NaN too.
        let tr = &mut r.trajectory;
        for k in 10..tr.x.len() {
            tr.x[k] = [f64::NAN; 4];
            tr.ee_height[k] = f64::NAN;
        }
        assert!(r.diverged());
        assert_eq!(r.held_up_from(), None);
        // A NaN height alone (the state finite) is not up either.
        let mut r = swingup(&mut pd, Robot::Acrobot, [PI, 0.0, 0.0, 0.0], 0.1);
        let last = r.trajectory.ee_height.len() - 1;
        r.trajectory.ee_height[last - 5] = f64::NAN;
        assert_eq!(r.held_up_from(), Some(r.trajectory.t[last - 4]));
    }

    #[test]
    fn a_huge_start_diverges_and_scores_nothing() {
        let mut c = ZeroController;
        let r = swingup(
            &mut c,
            Robot::Pendubot,
            [-1e308, 1e308, -1e308, 1e308],
            0.02,
        );
        assert!(r.diverged());
        assert_eq!(r.held_up_from(), None);
        let finite_up = r
            .trajectory
            .ee_height
            .iter()
            .filter(|h| h.is_finite() && **h > 0.45);
        assert!((r.uptime_s - finite_up.count() as f64 * DT).abs() < 1e-12);
    }

    #[test]
    fn a_failed_final_write_of_the_csv_is_reported() {
        // The whole file fits the buffer: only the flush at the end meets the full disk.
        let r = swingup(
            &mut ZeroController,
            Robot::Acrobot,
            [0.1, 0.0, 0.0, 0.0],
            0.01,
        );
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let e = r
            .trajectory
            .write_csv(std::io::BufWriter::new(full))
            .unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::StorageFull);
    }

    #[test]
    fn fully_actuated_stabiliser_scores_about_0_8() {
        let mut pd = PdStabiliser::new(MODEL_1_1, PdConfig::default()).unwrap();
        let mut scores = vec![];
        for seed in 0..3 {
            let r = compete(&mut pd, Robot::Pendubot, seed);
            assert!(r.swingups >= 14, "seed {seed}: {} swing-ups", r.swingups);
            scores.push(r.score);
        }
        let mean = scores.iter().sum::<f64>() / 3.0;
        eprintln!("PD competition scores {scores:?}");
        assert!((0.75..=0.9).contains(&mean), "{scores:?}");
        // A plain swing-up from hanging down: held from some time under 2 s on.
        let r = swingup(&mut pd, Robot::Acrobot, [0.0; 4], 5.0);
        let t_up = r.held_up_from().unwrap();
        assert!(t_up > 0.1 && t_up < 2.0, "{t_up}");
        // Zero controller from hanging down never gets up outside the resets' pushes.
        let r = compete(&mut ZeroController, Robot::Pendubot, 0);
        assert!(r.score < mean);
    }

    #[test]
    fn csv_has_realaigym_columns() {
        let mut c = ZeroController;
        let r = swingup(&mut c, Robot::Acrobot, [0.1, 0.0, 0.0, 0.0], 0.01);
        let mut buf = vec![];
        r.trajectory.write_csv(&mut buf).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            "time,pos_meas1,pos_meas2,vel_meas1,vel_meas2,tau_con1,tau_con2"
        );
        assert_eq!(lines.len(), 6);
        assert!(lines[1].starts_with("0,0.1,0,0,0,0,0"));
    }
}
