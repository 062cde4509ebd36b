//! Timing of a controller in a closed-loop run: the solve-time distribution for `bench`.

use crate::controller::{Controller, SolveOutcome, StepTiming};
use crate::model::State;
use serde::Serialize;
use std::time::Instant;

/// Median, 99th and 99.9th percentiles (nearest rank) and maximum of a sample.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Stats {
    /// Median.
    pub median: f64,
    /// 99th percentile, nearest rank.
    pub p99: f64,
    /// 99.9th percentile, nearest rank.
    pub p999: f64,
    /// Maximum.
    pub max: f64,
}

impl Stats {
    /// Statistics of `samples`, `None` when empty.
    pub fn of(samples: &[f64]) -> Option<Stats> {
        if samples.is_empty() {
            return None;
        }
        let mut s = samples.to_vec();
        s.sort_by(f64::total_cmp);
        let n = s.len();
        let rank = |p: f64| s[((p * n as f64).ceil() as usize).clamp(1, n) - 1];
        let median = if n % 2 == 1 {
            s[n / 2]
        } else {
            0.5 * (s[n / 2 - 1] + s[n / 2])
        };
        Some(Stats {
            median,
            p99: rank(0.99),
            p999: rank(0.999),
            max: s[n - 1],
        })
    }
}

/// What the timer saw in one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepSample {
    /// Host-measured wall time of `control` (us).
    pub control_us: f64,
    /// Host-measured wall time of `after_output` (us).
    pub after_output_us: f64,
    /// What the controller reported, if anything.
    pub reported: Option<StepTiming>,
}

/// Wraps a controller and records the timing of every step.
pub struct TimedController<'a> {
    inner: &'a mut dyn Controller,
    pending_control_us: f64,
    /// One entry per step (control call plus its `after_output`).
    pub samples: Vec<StepSample>,
}

impl<'a> TimedController<'a> {
    /// Time `inner`.
    pub fn new(inner: &'a mut dyn Controller) -> Self {
        TimedController {
            inner,
            pending_control_us: 0.0,
            samples: Vec::new(),
        }
    }
}

impl Controller for TimedController<'_> {
    fn name(&self) -> String {
        self.inner.name()
    }
    fn settings(&self) -> String {
        self.inner.settings()
    }
    fn control(&mut self, x: &State, t: f64) -> [f64; 2] {
        let t0 = Instant::now();
        let u = self.inner.control(x, t);
        self.pending_control_us = t0.elapsed().as_secs_f64() * 1e6;
        u
    }
    fn reset(&mut self) {
        self.inner.reset();
    }
    fn after_output(&mut self) {
        let t0 = Instant::now();
        self.inner.after_output();
        let after = t0.elapsed().as_secs_f64() * 1e6;
        self.samples.push(StepSample {
            control_us: self.pending_control_us,
            after_output_us: after,
            reported: self.inner.last_timing(),
        });
    }
    fn last_timing(&self) -> Option<StepTiming> {
        self.inner.last_timing()
    }
}

/// Where the figures of a [`TimingReport`] come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum TimingSource {
    /// The controller's own [`StepTiming`] reports.
    Controller,
    /// The host's wall clock around `control` (feedback) and `after_output` (preparation).
    Host,
}

/// The solve-time distribution of a run (us).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TimingReport {
    /// Where the figures come from.
    pub source: TimingSource,
    /// Steps timed.
    pub steps: usize,
    /// Steps in which the controller solved (reported a timing); all steps for host timing.
    pub solves: usize,
    /// Preparation phase.
    pub prep_us: Option<Stats>,
    /// Feedback phase.
    pub feedback_us: Option<Stats>,
    /// Whole solves (preparation plus feedback when the controller reports no total).
    pub solve_us: Option<Stats>,
    /// Median QP iterations per solve.
    pub qp_iter_median: Option<f64>,
    /// Solves reported as failed.
    pub failures: usize,
    /// Whole `control` calls, every call (the host's wall clock).
    pub call_us: Option<Stats>,
    /// The controller's time budget per call (us), when it has one.
    pub budget_us: Option<f64>,
    /// Calls longer than the budget on the host's wall clock.
    pub over_budget_wall: usize,
    /// Calls that used more than the budget on the controller's own clock.
    pub over_budget_own: usize,
}

impl TimingReport {
    /// Summarise `samples`: the controller's reports where it gives them, the host's clock
    /// otherwise; calls over `budget_us` counted on both clocks.
    pub fn from_samples(samples: &[StepSample], budget_us: Option<f64>) -> TimingReport {
        let calls: Vec<f64> = samples.iter().map(|s| s.control_us).collect();
        let over = |v: f64| budget_us.is_some_and(|b| v > b);
        let over_budget_wall = calls.iter().filter(|v| over(**v)).count();
        let over_budget_own = samples
            .iter()
            .filter_map(|s| s.reported.and_then(|r| r.budget_used_us))
            .filter(|v| over(*v))
            .count();
        let report = Self::phases(samples);
        TimingReport {
            call_us: Stats::of(&calls),
            budget_us,
            over_budget_wall,
            over_budget_own,
            ..report
        }
    }

    fn phases(samples: &[StepSample]) -> TimingReport {
        let reported: Vec<StepTiming> = samples.iter().filter_map(|s| s.reported).collect();
        if reported.is_empty() {
            let fb: Vec<f64> = samples.iter().map(|s| s.control_us).collect();
            let prep: Vec<f64> = samples.iter().map(|s| s.after_output_us).collect();
            let whole: Vec<f64> = samples
                .iter()
                .map(|s| s.control_us + s.after_output_us)
                .collect();
            return TimingReport {
                source: TimingSource::Host,
                steps: samples.len(),
                solves: samples.len(),
                prep_us: Stats::of(&prep),
                feedback_us: Stats::of(&fb),
                solve_us: Stats::of(&whole),
                qp_iter_median: None,
                failures: 0,
                call_us: None,
                budget_us: None,
                over_budget_wall: 0,
                over_budget_own: 0,
            };
        }
        let col = |f: fn(&StepTiming) -> Option<f64>| -> Vec<f64> {
            reported.iter().filter_map(f).collect()
        };
        let prep = col(|r| r.prepare_us);
        let fb = col(|r| r.feedback_us);
        let mut whole = col(|r| r.solve_us);
        if whole.is_empty() {
            whole = reported
                .iter()
                .filter_map(|r| match (r.prepare_us, r.feedback_us) {
                    (Some(p), Some(f)) => Some(p + f),
                    _ => None,
                })
                .collect();
        }
        let iters: Vec<f64> = col(|r| r.qp_iterations.map(f64::from));
        TimingReport {
            source: TimingSource::Controller,
            steps: samples.len(),
            solves: reported.len(),
            prep_us: Stats::of(&prep),
            feedback_us: Stats::of(&fb),
            solve_us: Stats::of(&whole),
            qp_iter_median: Stats::of(&iters).map(|s| s.median),
            failures: reported
                .iter()
                .filter(|r| r.outcome == Some(SolveOutcome::Failed))
                .count(),
            call_us: None,
            budget_us: None,
            over_budget_wall: 0,
            over_budget_own: 0,
        }
    }
}

/// Largest decimal exponent of the fuzzed huge states (`1e300`).
const FUZZ_MAX_EXPONENT: i32 = 300;

/// Wall times (us) of `count` calls of `controller` on fuzzed measurements, and how many of
/// them answered a non-finite torque: any finite state
/// (angles within four turns and speeds to 40 rad/s, or any magnitude up to `1e300`), at times
/// that mostly follow the 2 ms cycle and sometimes jump ahead (as after a reset), each call
/// followed by its `after_output`.
pub fn fuzz_calls(controller: &mut dyn Controller, count: usize, seed: u64) -> (Vec<f64>, usize) {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut t = 0.0;
    let mut times = Vec::with_capacity(count);
    let mut non_finite = 0;
    for _ in 0..count {
        let x: State = if rng.gen_bool(0.5) {
            let q = 4.0 * std::f64::consts::TAU;
            [
                rng.gen_range(-q..q),
                rng.gen_range(-q..q),
                rng.gen_range(-40.0..40.0),
                rng.gen_range(-40.0..40.0),
            ]
        } else {
            std::array::from_fn(|_| {
                let sign = if rng.gen_bool(0.5) { 1.0 } else { -1.0 };
                sign * 10f64.powi(rng.gen_range(-FUZZ_MAX_EXPONENT..=FUZZ_MAX_EXPONENT))
            })
        };
        t += if rng.gen_bool(0.9) {
            crate::model::DT
        } else {
            rng.gen_range(0.0..2.0)
        };
        let t0 = Instant::now();
        let u = controller.control(&x, t);
        times.push(t0.elapsed().as_secs_f64() * 1e6);
        non_finite += usize::from(!u.iter().all(|v| v.is_finite()));
        controller.after_output();
    }
    (times, non_finite)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_nearest_rank() {
        let v: Vec<f64> = (1..=200).map(f64::from).collect();
        let s = Stats::of(&v).unwrap();
        assert_eq!(s.median, 100.5);
        assert_eq!(s.p99, 198.0);
        assert_eq!(s.max, 200.0);
        let s = Stats::of(&[3.0, 1.0, 2.0]).unwrap();
        assert_eq!((s.median, s.p99, s.max), (2.0, 3.0, 3.0));
        assert!(Stats::of(&[]).is_none());
    }

    #[test]
    fn one_sample_per_controller_call_in_a_competition_run() {
        let mut z = crate::controller::ZeroController;
        let mut timed = TimedController::new(&mut z);
        let run = crate::competition::compete(&mut timed, crate::model::Robot::Acrobot, 4);
        assert_eq!(timed.samples.len(), run.controller_calls);
        assert_eq!(run.controller_calls, 30000 - 15 * 100);
        let r = TimingReport::from_samples(&timed.samples, None);
        assert_eq!((r.source, r.steps), (TimingSource::Host, 28500));
        assert_eq!(r.call_us.unwrap().max, r.feedback_us.unwrap().max);
        assert!(r.solve_us.unwrap().max >= r.feedback_us.unwrap().max);
    }

    #[test]
    fn fuzzed_calls_are_timed_one_by_one() {
        let mut z = crate::controller::ZeroController;
        let (times, non_finite) = fuzz_calls(&mut z, 100, 1);
        assert_eq!((times.len(), non_finite), (100, 0));
        assert!(times.iter().all(|t| t.is_finite() && *t >= 0.0));
    }

    #[test]
    fn controller_reports_take_precedence() {
        let rep = |p, f, it, ok| StepSample {
            control_us: 1000.0,
            after_output_us: 1000.0,
            reported: Some(StepTiming {
                prepare_us: Some(p),
                feedback_us: Some(f),
                qp_iterations: Some(it),
                outcome: Some(if ok {
                    SolveOutcome::Solved
                } else {
                    SolveOutcome::Failed
                }),
                ..StepTiming::default()
            }),
        };
        let held = StepSample {
            control_us: 0.1,
            after_output_us: 0.1,
            reported: None,
        };
        let s = [
            rep(10.0, 2.0, 3, true),
            held,
            rep(20.0, 4.0, 5, false),
            rep(30.0, 6.0, 4, true),
        ];
        let r = TimingReport::from_samples(&s, Some(500.0));
        assert_eq!(r.source, TimingSource::Controller);
        // Three calls of 1000 us and one of 0.1 us against a 500 us budget on the wall clock;
        // none reported its own clock's use.
        assert_eq!((r.over_budget_wall, r.over_budget_own), (3, 0));
        assert_eq!(r.call_us.unwrap().p999, 1000.0);
        assert_eq!((r.steps, r.solves, r.failures), (4, 3, 1));
        assert_eq!(r.prep_us.unwrap().median, 20.0);
        assert_eq!(r.feedback_us.unwrap().max, 6.0);
        assert_eq!(r.solve_us.unwrap().median, 24.0);
        assert_eq!(r.qp_iter_median, Some(4.0));
        let mut own = rep(1.0, 1.0, 1, true);
        if let Some(t) = own.reported.as_mut() {
            t.budget_used_us = Some(600.0);
        }
        let r = TimingReport::from_samples(&[own, held], Some(500.0));
        assert_eq!((r.over_budget_wall, r.over_budget_own), (1, 1));
        let r = TimingReport::from_samples(&[held, held], None);
        assert_eq!(r.source, TimingSource::Host);
        assert_eq!(r.solve_us.unwrap().max, 0.2);
    }
}
