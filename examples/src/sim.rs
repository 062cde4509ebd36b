//! The RealAIGym simulator step (`docs/protocols.md` §1): measurement (delay, velocity noise),
//! controller call, responsiveness, torque noise, clip, perturbation, RK4.

use crate::controller::Controller;
use crate::model::{Params, State, DT};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;

/// A standard normal sample (Box-Muller; the second value is discarded so that draws stay independent
/// of how many are consumed).
pub fn standard_normal<R: Rng + ?Sized>(rng: &mut R) -> f64 {
    // u1 in (0, 1] so that ln(u1) is finite.
    let u1: f64 = 1.0 - rng.gen::<f64>();
    let u2: f64 = rng.gen::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// One Gaussian torque pulse `amplitude exp(-(t - centre)^2 / (2 width^2))`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pulse {
    /// Centre time (s).
    pub centre: f64,
    /// Width sigma (s).
    pub width: f64,
    /// Signed amplitude (N m).
    pub amplitude: f64,
}

impl Pulse {
    /// Torque of this pulse at time `t`.
    pub fn at(&self, t: f64) -> f64 {
        let d = (t - self.centre) / self.width;
        self.amplitude * (-0.5 * d * d).exp()
    }
}

/// External torque perturbations per joint, added after the clip.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Perturbation {
    /// Pulses on joint 1 and on joint 2.
    pub pulses: [Vec<Pulse>; 2],
}

impl Perturbation {
    /// Perturbation torque at time `t`.
    pub fn at(&self, t: f64) -> [f64; 2] {
        [0, 1].map(|j| self.pulses[j].iter().map(|p| p.at(t)).sum())
    }
}

/// Simulator settings; [`SimConfig::new`] gives an ideal simulator (no delay, noise or lag).
#[derive(Clone, Debug, PartialEq)]
pub struct SimConfig {
    /// Plant parameters.
    pub params: Params,
    /// Per-joint torque limit of the plant (N m) (0 on a joint that cannot be driven).
    pub torque_limit: [f64; 2],
    /// Integration step (s).
    pub dt: f64,
    /// Measurement delay of the whole state (s).
    pub delay: f64,
    /// Sigma of the Gaussian noise on the measured velocities (rad/s).
    pub velocity_noise: f64,
    /// Per-joint sigma of the Gaussian torque noise (N m).
    pub torque_noise: [f64; 2],
    /// Motor responsiveness `k_resp` (1 = ideal).
    pub responsiveness: f64,
    /// External torque perturbations.
    pub perturbation: Perturbation,
}

impl SimConfig {
    /// Ideal simulator of `params` with the given per-joint torque limit, at `dt = 0.002 s`.
    pub fn new(params: Params, torque_limit: [f64; 2]) -> Self {
        SimConfig {
            params,
            torque_limit,
            dt: DT,
            delay: 0.0,
            velocity_noise: 0.0,
            torque_noise: [0.0; 2],
            responsiveness: 1.0,
            perturbation: Perturbation::default(),
        }
    }

    /// Number of history entries the delay reaches back, `int(delay / dt) + 1` (1 = current state).
    pub fn delay_steps(&self) -> usize {
        // Truncation as Python's int() does, floating-point quotient included.
        (self.delay / self.dt) as usize + 1
    }
}

/// What one simulator step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepRecord {
    /// Time before the step (s).
    pub t: f64,
    /// True state before the step.
    pub x: State,
    /// Measured state handed to the controller.
    pub x_meas: State,
    /// Torque the controller (or reset routine) asked for.
    pub u_cmd: [f64; 2],
    /// Torque applied to the plant over the step.
    pub u_applied: [f64; 2],
}

/// The simulator: plant state, time, motor state, measurement history and noise generator.
#[derive(Clone, Debug)]
pub struct Simulator {
    cfg: SimConfig,
    x: State,
    t: f64,
    u_last: [f64; 2],
    history: VecDeque<State>,
    rng: ChaCha8Rng,
    steps: u64,
}

impl Simulator {
    /// A simulator at `x0`, time 0, with its noise generator seeded by `seed`.
    pub fn new(cfg: SimConfig, x0: State, seed: u64) -> Self {
        let mut history = VecDeque::with_capacity(cfg.delay_steps());
        history.push_back(x0);
        Simulator {
            cfg,
            x: x0,
            t: 0.0,
            u_last: [0.0; 2],
            history,
            rng: ChaCha8Rng::seed_from_u64(seed),
            steps: 0,
        }
    }

    /// Current true state.
    pub fn state(&self) -> State {
        self.x
    }

    /// Current time (s) (step count times `dt`, so no round-off accumulates).
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Settings.
    pub fn config(&self) -> &SimConfig {
        &self.cfg
    }

    /// Step 1: the measured state, `x(t - delay) + noise` on the velocities.
    pub fn measure(&mut self) -> State {
        let n = self.cfg.delay_steps();
        let len = self.history.len();
        // history.back() is the current state, i.e. Python's x_values[-1]; reach back n entries,
        // or to the oldest one stored.
        let mut x = self.history[len - n.min(len)];
        if self.cfg.velocity_noise > 0.0 {
            for v in &mut x[2..] {
                *v += self.cfg.velocity_noise * standard_normal(&mut self.rng);
            }
        }
        x
    }

    /// Step 3: responsiveness, torque noise, clip, then the perturbation of this step.
    pub fn applied_torque(&mut self, u: [f64; 2]) -> [f64; 2] {
        let k = self.cfg.responsiveness;
        let resp = [0, 1].map(|j| self.u_last[j] + k * (u[j] - self.u_last[j]));
        self.u_last = resp;
        let pert = self.cfg.perturbation.at(self.t);
        [0, 1].map(|j| {
            let mut v = resp[j];
            if self.cfg.torque_noise[j] > 0.0 {
                v += self.cfg.torque_noise[j] * standard_normal(&mut self.rng);
            }
            let lim = self.cfg.torque_limit[j];
            v.clamp(-lim, lim) + pert[j]
        })
    }

    /// Step 4: one RK4 step with `tau` held; records the new state in the history.
    pub fn integrate(&mut self, tau: [f64; 2]) {
        self.x = self.cfg.params.rk4_step(&self.x, tau, self.cfg.dt);
        self.steps += 1;
        self.t = self.steps as f64 * self.cfg.dt;
        let keep = self.cfg.delay_steps();
        self.history.push_back(self.x);
        while self.history.len() > keep {
            self.history.pop_front();
        }
    }

    /// One full step with the torque `u` commanded by something other than a controller (a reset).
    pub fn step_with(&mut self, u: [f64; 2]) -> StepRecord {
        let x_meas = self.measure();
        self.step_measured(x_meas, u)
    }

    /// Steps 3 and 4 with the torque `u`, after the measurement `x_meas` was taken.
    pub fn step_measured(&mut self, x_meas: State, u: [f64; 2]) -> StepRecord {
        let (t, x) = (self.t, self.x);
        let u_applied = self.applied_torque(u);
        self.integrate(u_applied);
        StepRecord {
            t,
            x,
            x_meas,
            u_cmd: u,
            u_applied,
        }
    }

    /// One full step of `docs/protocols.md` §1 with `controller`; `after_output` is called once
    /// the torque is decided.
    pub fn step<C: Controller + ?Sized>(&mut self, controller: &mut C) -> StepRecord {
        let x_meas = self.measure();
        self.step_controlled(x_meas, controller)
    }

    /// Steps 2 to 4 with `controller`, after the measurement `x_meas` was taken.
    pub fn step_controlled<C: Controller + ?Sized>(
        &mut self,
        x_meas: State,
        controller: &mut C,
    ) -> StepRecord {
        let (t, x) = (self.t, self.x);
        let u = controller.control(&x_meas, t);
        let u_applied = self.applied_torque(u);
        controller.after_output();
        self.integrate(u_applied);
        StepRecord {
            t,
            x,
            x_meas,
            u_cmd: u,
            u_applied,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::ZeroController;
    use crate::model::{MODEL_1_0, MODEL_1_1};

    /// Returns a fixed torque and records what it was shown.
    struct Probe {
        u: [f64; 2],
        seen: Vec<(State, f64)>,
    }
    impl Controller for Probe {
        fn name(&self) -> String {
            "probe".into()
        }
        fn control(&mut self, x: &State, t: f64) -> [f64; 2] {
            self.seen.push((*x, t));
            self.u
        }
        fn reset(&mut self) {}
    }

    const X0: State = [0.3, -0.7, 1.1, -2.0];

    #[test]
    fn ideal_step_is_one_rk4_step_of_the_reference() {
        let mut sim = Simulator::new(SimConfig::new(MODEL_1_1, [6.0, 6.0]), X0, 0);
        let mut c = Probe {
            u: [0.5, -1.2],
            seen: vec![],
        };
        let r = sim.step(&mut c);
        assert_eq!(r.u_applied, [0.5, -1.2]);
        assert_eq!(c.seen, vec![(X0, 0.0)]);
        let expect = [
            0.30225689667884814,
            -0.7041063363562711,
            1.1568030195247414,
            -2.1061462414148995,
        ];
        for (got, want) in sim.state().iter().zip(expect) {
            assert!((got - want).abs() < 1e-12);
        }
        let mut sim = Simulator::new(SimConfig::new(MODEL_1_0, [6.0, 6.0]), X0, 0);
        sim.step(&mut c);
        assert!((sim.state()[2] - 1.1272240414214734).abs() < 1e-12);
        assert!((sim.time() - 0.002).abs() < 1e-15);
    }

    #[test]
    fn clip_then_perturbation() {
        let mut cfg = SimConfig::new(MODEL_1_1, [0.0, 6.0]);
        cfg.perturbation.pulses[0].push(Pulse {
            centre: 0.0,
            width: 0.1,
            amplitude: 10.0,
        });
        let mut sim = Simulator::new(cfg, X0, 0);
        let tau = sim.applied_torque([3.0, 8.0]);
        // Passive joint clipped to 0, then the 10 N m pulse (at its centre) added beyond the limit.
        assert_eq!(tau, [10.0, 6.0]);
    }

    #[test]
    fn responsiveness_is_a_first_order_lag_on_the_command() {
        let mut cfg = SimConfig::new(MODEL_1_1, [6.0, 6.0]);
        cfg.responsiveness = 0.5;
        let mut sim = Simulator::new(cfg, X0, 0);
        assert_eq!(sim.applied_torque([4.0, -2.0]), [2.0, -1.0]);
        assert_eq!(sim.applied_torque([4.0, -2.0]), [3.0, -1.5]);
        // The lag state is the unclipped responsive value: 3 + 0.5 (20 - 3) = 11.5, clipped to 6.
        assert_eq!(sim.applied_torque([20.0, -2.0]), [6.0, -1.75]);
        assert_eq!(sim.applied_torque([0.0, 0.0]), [5.75, -0.875]);
    }

    #[test]
    fn delay_reaches_back_int_delay_over_dt_steps() {
        let mut cfg = SimConfig::new(MODEL_1_1, [6.0, 6.0]);
        cfg.delay = 0.01; // int(0.01 / 0.002) = 5
        assert_eq!(cfg.delay_steps(), 6);
        let mut c = Probe {
            u: [0.3, -0.2],
            seen: vec![],
        };
        let mut truth = vec![];
        let mut sim = Simulator::new(cfg, X0, 0);
        for _ in 0..12 {
            truth.push(sim.state());
            sim.step(&mut c);
        }
        for (k, (xm, t)) in c.seen.iter().enumerate() {
            assert!((t - k as f64 * 0.002).abs() < 1e-15);
            let src = k.saturating_sub(5);
            assert_eq!(*xm, truth[src], "step {k}");
        }
        // Truncation, as Python's int(): int(0.0059 / 0.002) = 2.
        let mut cfg = SimConfig::new(MODEL_1_1, [6.0, 6.0]);
        cfg.delay = 0.0059;
        assert_eq!(cfg.delay_steps(), 3);
    }

    #[test]
    fn velocity_noise_only_on_velocities_with_the_given_sigma() {
        let mut cfg = SimConfig::new(MODEL_1_1, [6.0, 6.0]);
        cfg.velocity_noise = 0.3;
        let mut sim = Simulator::new(cfg, [0.0; 4], 7);
        let n = 20000;
        let (mut s, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let m = sim.measure();
            assert_eq!(&m[..2], &[0.0, 0.0]);
            s += m[2];
            s2 += m[2] * m[2];
        }
        let mean = s / n as f64;
        let sd = (s2 / n as f64 - mean * mean).sqrt();
        // Standard error of the mean is 0.3 / sqrt(20000) = 0.002; of the sd about 0.0015.
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((sd - 0.3).abs() < 0.01, "{sd}");
    }

    #[test]
    fn torque_noise_before_clip_and_deterministic_per_seed() {
        let mut cfg = SimConfig::new(MODEL_1_1, [0.0, 6.0]);
        cfg.torque_noise = [0.0, 1.0];
        let mut a = Simulator::new(cfg.clone(), [0.0; 4], 3);
        let mut b = Simulator::new(cfg, [0.0; 4], 3);
        let mut z = ZeroController;
        for _ in 0..50 {
            let (ra, rb) = (a.step(&mut z), b.step(&mut z));
            assert_eq!(ra, rb);
            assert_eq!(ra.u_applied[0], 0.0);
            assert!(ra.u_applied[1].abs() <= 6.0);
        }
        assert!(a.state()[1] != 0.0);
    }
}
