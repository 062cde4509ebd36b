//! The 3rd AI Olympics simulation protocol (`realaigym.md` §3): 60 s on model 1.1, 15 resets by a PID
//! with gravity compensation toward random targets, score = uptime / 60.

use crate::controller::Controller;
use crate::model::{Params, Robot, State, DT, MODEL_1_1, TORQUE_LIMIT};
use crate::sim::{SimConfig, Simulator, StepRecord};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::f64::consts::PI;

/// Length of a competition run (s).
pub const T_FINAL: f64 = 60.0;
/// Number of resets (disturbances) in a run.
pub const N_RESETS: usize = 15;
/// Reset `k` starts at about `k` times this (s).
pub const RESET_PERIOD: f64 = 3.75;
/// Half-width of the uniform jitter of each reset start (s).
pub const RESET_JITTER: f64 = 1.0;
/// Duration of one reset (s).
pub const RESET_DURATION: f64 = 0.2;
/// Proportional gain of the reset PID (N m / rad).
pub const RESET_KP: f64 = 10.0;
/// Integral gain of the reset PID (N m / (rad s)).
pub const RESET_KI: f64 = 0.1;
/// Derivative gain of the reset PID (N m s / rad).
pub const RESET_KD: f64 = 1.0;
/// Clip of the reset PID output before gravity compensation (N m).
pub const RESET_PID_CLIP: f64 = 6.0;
/// The end effector counts as up above this fraction of `l1 + l2`.
pub const UPTIME_FRACTION: f64 = 0.9;
/// A swing-up is counted when the end effector rises above the threshold and stays there this long (s).
pub const SWINGUP_HOLD: f64 = 1.0;

/// Number of whole simulator steps in `duration`.
pub fn steps_in(duration: f64) -> usize {
    (duration / DT).round() as usize
}

/// One reset of the protocol.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ResetEvent {
    /// Index of the first step of the reset (start time = `start_step * dt`).
    pub start_step: usize,
    /// Number of steps the reset lasts.
    pub steps: usize,
    /// Target `(q1, q2)` of the reset PID (rad).
    pub target: [f64; 2],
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

    /// The competition's schedule for `seed`: reset `k` = 1..15 at `3.75 k +- U(1) s`, 0.2 s long,
    /// toward a target uniform in `[-pi, pi)^2`, start snapped to the step grid.
    pub fn random(seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let resets = (1..=N_RESETS)
            .map(|k| {
                let start = RESET_PERIOD * k as f64 + rng.gen_range(-RESET_JITTER..RESET_JITTER);
                let target = [rng.gen_range(-PI..PI), rng.gen_range(-PI..PI)];
                ResetEvent {
                    start_step: steps_in(start),
                    steps: steps_in(RESET_DURATION),
                    target,
                }
            })
            .collect();
        Schedule { resets }
    }

    /// The reset that step `k` belongs to, if any.
    pub fn active(&self, k: usize) -> Option<&ResetEvent> {
        self.resets.iter().find(|r| r.contains(k))
    }
}

/// The reset routine: PID on both joints toward a target, clipped, plus gravity compensation.
#[derive(Clone, Debug)]
pub struct ResetPid {
    params: Params,
    target: [f64; 2],
    integral: [f64; 2],
}

impl ResetPid {
    /// A PID toward `target` with its integrator at zero.
    pub fn new(params: Params, target: [f64; 2]) -> Self {
        ResetPid {
            params,
            target,
            integral: [0.0; 2],
        }
    }

    /// Torque for state `x`; advances the integrator by one step.
    pub fn torque(&mut self, x: &State) -> [f64; 2] {
        let g = self.params.gravity(x[0], x[1]);
        [0, 1].map(|j| {
            let e = self.target[j] - x[j];
            self.integral[j] += e * DT;
            let pid = RESET_KP * e + RESET_KI * self.integral[j] - RESET_KD * x[2 + j];
            pid.clamp(-RESET_PID_CLIP, RESET_PID_CLIP) - g[j]
        })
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

/// Result of a run.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// Robot driven.
    pub robot: Robot,
    /// Length of the run (s).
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
    /// The resets applied.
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

/// The competition plant: model 1.1, torque accepted on both joints up to 6 N m, ideal sensors.
pub fn competition_sim_config() -> SimConfig {
    SimConfig::new(MODEL_1_1, [TORQUE_LIMIT; 2])
}

/// Run `controller` on `cfg` from `x0` for `t_final` seconds with the resets of `schedule`.
///
/// During a reset the controller is not called; its next call simply comes later.
pub fn run(
    controller: &mut dyn Controller,
    robot: Robot,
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
    let mut pid: Option<(usize, ResetPid)> = None;
    let mut calls = 0;
    let mut max_passive: f64 = 0.0;
    for k in 0..n {
        let rec = match schedule.active(k) {
            Some(reset) => {
                if pid.as_ref().map(|(s, _)| *s) != Some(reset.start_step) {
                    pid = Some((reset.start_step, ResetPid::new(params, reset.target)));
                }
                let x = sim.state();
                let u = pid.as_mut().map_or([0.0; 2], |(_, p)| p.torque(&x));
                sim.step_with(u)
            }
            None => {
                calls += 1;
                let r = sim.step(controller);
                max_passive = max_passive.max(r.u_cmd[robot.passive_joint()].abs());
                r
            }
        };
        traj.push(&rec, &params);
    }
    let up = uptime(&traj.ee_height, threshold, DT);
    RunResult {
        robot,
        t_final,
        uptime_s: up,
        score: up / t_final,
        swingups: count_swingups(&traj.ee_height, threshold, steps_in(SWINGUP_HOLD)),
        controller_calls: calls,
        max_passive_torque: max_passive,
        schedule: schedule.clone(),
        trajectory: traj,
    }
}

/// The competition for `seed`: 60 s from hanging down at rest with the seed's reset schedule.
pub fn compete(controller: &mut dyn Controller, robot: Robot, seed: u64) -> RunResult {
    controller.reset();
    run(
        controller,
        robot,
        competition_sim_config(),
        [0.0; 4],
        T_FINAL,
        &Schedule::random(seed),
        seed,
    )
}

/// One swing-up run without resets on the competition plant.
pub fn swingup(
    controller: &mut dyn Controller,
    robot: Robot,
    x0: State,
    t_final: f64,
) -> RunResult {
    controller.reset();
    run(
        controller,
        robot,
        competition_sim_config(),
        x0,
        t_final,
        &Schedule::none(),
        0,
    )
}

/// Largest joint-1 speed of a random recovery start (rad/s): what a reset hands back at most.
pub const RECOVERY_SPEED_1: f64 = 15.0;
/// Largest joint-2 speed of a random recovery start (rad/s).
pub const RECOVERY_SPEED_2: f64 = 7.0;

/// The random recovery starts of seed `seed`: any angles, speeds up to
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

/// For each start, the time from which the end effector stays above the threshold until
/// `t_final` (`None`: not held at the end). Competition plant, no resets.
pub fn recoveries(
    controller: &mut dyn Controller,
    robot: Robot,
    starts: &[State],
    t_final: f64,
) -> Vec<Option<f64>> {
    starts
        .iter()
        .map(|x0| {
            controller.reset();
            run(
                controller,
                robot,
                competition_sim_config(),
                *x0,
                t_final,
                &Schedule::none(),
                0,
            )
            .held_up_from()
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
