//! How high an underactuated robot could score on a competition stage: from the state each reset
//! hands the controller, the shortest time to the uptime line that an offline optimiser finds
//! for an open-loop torque sequence (`docs/protocols.md` §6).
//!
//! The optimiser knows the plant exactly (the stage's model, the simulator's own 2 ms RK4 steps),
//! has unlimited time, keeps the stage's limit checks (`|q| <= 3.5 pi`, `|dq| <= 20 rad/s`) and
//! the passive joint's zero torque, and needs only to touch the line, not to stay up. Every
//! reset is taken to start from upright at rest, as a fully actuated PD stabiliser leaves it:
//! the states at the resets' ends are the PD's run's. So the score it reports, the time the
//! resets leave minus these swing-ups, is what no controller of that robot beats, up to the
//! optimiser missing a faster swing-up (it is a local method with several starts).

use crate::competition::{compete_stage, steps_in, swingup_stage, Limits, Stage, UPTIME_FRACTION};
use crate::controller::Controller;
use crate::controller::{PdConfig, PdStabiliser};
use crate::model::{Params, Robot, State, DT, MODEL_1_1, TORQUE_LIMIT};
use generated::PendulumParams;
use rayon::prelude::*;
use serde::Serialize;

/// Longest swing-up searched for (s).
pub const MAX_SWINGUP: f64 = 3.0;
/// Longest hold above the line a swing-up may be asked for (s).
pub const MAX_HOLD: f64 = 2.0;
/// The horizons tried grow by this many simulator steps (50 ms); between the last without a
/// crossing and the first with one, they are bisected.
const HORIZON_STRIDE: usize = 25;
/// Starts of the optimiser per horizon.
const STARTS: usize = 16;
/// How far inside the stage's limit checks the optimiser keeps (rad, rad/s): a margin for the
/// penalty's slight overshoot (the verified roll-out must pass the checks themselves).
const LIMIT_MARGIN: f64 = 0.5;
/// Weight of the squared excess over the limits less [`LIMIT_MARGIN`], per simulator step,
/// against the final height in metres.
const LIMIT_PENALTY: f64 = 10.0;
/// With a hold, the optimiser aims this far above the line (m), so that the roll-out that
/// counts clears it.
const HOLD_MARGIN: f64 = 0.005;
/// Weight of the squared height deficit (m^2) per simulator step of the hold.
const HOLD_WEIGHT: f64 = 100.0;
/// The hold of the second search for the bound proper (s; see [`fastest_to_line`]).
const TOUCH_ALSO_HELD: f64 = 0.5;
/// L-BFGS iterations per horizon and start.
const ITERATIONS: usize = 60;
/// L-BFGS memory.
const MEMORY: usize = 8;
/// The line search's sufficient decrease (Armijo's constant).
const ARMIJO: f64 = 1e-4;
/// The line search's most halvings of the step before L-BFGS stops.
const MAX_HALVINGS: usize = 30;

/// One swing-up of the bound: where the controller takes over and how soon it can be up.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct SwingUp {
    /// Time the controller takes over (s): 0 or the end of a reset.
    pub start: f64,
    /// The state it is handed.
    pub x0: State,
    /// Time until the next reset starts, or the run ends (s).
    pub window: f64,
    /// Shortest time to the line found (s); `None` if none within [`MAX_SWINGUP`].
    pub to_line: Option<f64>,
    /// The controller's own time to the line from the same state (s).
    pub controller_to_line: Option<f64>,
    /// The fully actuated PD's time to the line from the same state (s).
    pub pd_to_line: Option<f64>,
}

/// The bound for one seed of a stage.
#[derive(Clone, Debug, Serialize)]
pub struct SeedBound {
    /// The seed of the reset schedule.
    pub seed: u64,
    /// How long the tip must stay above the line for a swing-up to count (s; 0: touching it).
    pub hold: f64,
    /// The swing-ups, in time order.
    pub swingups: Vec<SwingUp>,
    /// Uptime the bound allows (s): the resets' own uptime plus each window less its swing-up.
    pub uptime_s: f64,
    /// `uptime_s / 60`.
    pub score: f64,
    /// The same for the controller's own times to the line (as if it stayed up from there).
    pub controller_score: f64,
    /// The fully actuated PD's score on the same schedule.
    pub pd_score: f64,
}

/// The model's parameters in the generated code's order for the stage's plant.
fn plant_params(stage: Stage) -> [f64; generated::NP] {
    match stage {
        Stage::Sim => PendulumParams::<f64>::model_1_1().to_array(),
        Stage::Hardware => PendulumParams::<f64>::model_1_0().to_array(),
    }
}

/// One simulator step of the stage's plant with its sensitivities, the torque on the active
/// joint (the generated robot's model: the plant's equations, its friction slope).
fn step(
    robot: Robot,
    p: &[f64; generated::NP],
    x: &State,
    u: f64,
) -> mpc_runtime::Sensitivity<f64, 4, 1> {
    match robot {
        Robot::Acrobot => generated::acrobot::rk4_sensitivity(x, &[u], p, DT),
        Robot::Pendubot => generated::pendubot::rk4_sensitivity(x, &[u], p, DT),
    }
}

/// End-effector height and its gradient in the angles (`docs/model.md` §5).
fn height(params: &Params, x: &State) -> (f64, [f64; 2]) {
    let [l1, l2] = params.l;
    let s12 = (x[0] + x[1]).sin();
    let dy2 = l2 * s12;
    (params.ee_height(x), [l1 * x[0].sin() + dy2, dy2])
}

/// Squared excess over the limits less [`LIMIT_MARGIN`], and its gradient (none without
/// limits).
fn limit_excess(limits: Option<Limits>, x: &State) -> (f64, State) {
    let mut value = 0.0;
    let mut grad = [0.0; 4];
    let Some(limits) = limits else {
        return (value, grad);
    };
    for (i, g) in grad.iter_mut().enumerate() {
        let limit = if i < 2 { limits.angle } else { limits.velocity };
        let kept = limit - LIMIT_MARGIN;
        let over = x[i].abs() - kept;
        if over > 0.0 {
            value += over * over;
            *g = 2.0 * over * x[i].signum();
        }
    }
    (value, grad)
}

/// The problem of one swing-up: reach as high as possible at the end of the torques `u = 6 sin(v)`, one per simulator step.
struct SwingUpProblem {
    robot: Robot,
    plant: Params,
    p: [f64; generated::NP],
    limits: Option<Limits>,
    x0: State,
    /// Steps the tip must then stay above the line (0: touching it is enough).
    hold: usize,
}

impl SwingUpProblem {
    /// The swing-up of `robot` from `x0` on `stage`'s plant, within its limits.
    fn new(robot: Robot, stage: Stage, x0: State, hold: usize) -> Self {
        let rules = stage.rules();
        SwingUpProblem {
            robot,
            plant: rules.plant,
            p: plant_params(stage),
            limits: rules.limits,
            x0,
            hold,
        }
    }

    /// The torques of the variables: `u = 6 sin(v)`, inside the limit whatever `v`.
    fn torque(v: f64) -> f64 {
        TORQUE_LIMIT * v.sin()
    }

    /// The variables of the torques `u` (clipped to the limit).
    fn variables(u: &[f64]) -> Vec<f64> {
        u.iter()
            .map(|u| (u / TORQUE_LIMIT).clamp(-1.0, 1.0).asin())
            .collect()
    }

    /// The objective and its gradient in `v`: the limit penalty plus, without a hold, minus the
    /// final height, with one the squared height deficit under the line over the last `hold`
    /// steps.
    fn objective(&self, v: &[f64], grad: &mut [f64]) -> f64 {
        let steps = v.len();
        let threshold = UPTIME_FRACTION * self.plant.upright_height() + HOLD_MARGIN;
        // The cost of the state after step `j` and its gradient.
        let node = |j: usize, x: &State| {
            let (mut c, mut g) = limit_excess(self.limits, x);
            c *= LIMIT_PENALTY;
            g.iter_mut().for_each(|g| *g *= LIMIT_PENALTY);
            let (y, dy) = height(&self.plant, x);
            if self.hold == 0 && j == steps {
                c -= y;
                g[0] -= dy[0];
                g[1] -= dy[1];
            } else if self.hold > 0 && j + self.hold >= steps && y < threshold {
                let deficit = threshold - y;
                c += HOLD_WEIGHT * deficit * deficit;
                g[0] -= 2.0 * HOLD_WEIGHT * deficit * dy[0];
                g[1] -= 2.0 * HOLD_WEIGHT * deficit * dy[1];
            }
            (c, g)
        };
        // The roll-out, each step's sensitivities and the gradient of the cost of its state.
        let mut sens = Vec::with_capacity(steps);
        let mut node_grads = Vec::with_capacity(steps);
        let mut x = self.x0;
        let mut f = 0.0;
        for (j, vj) in v.iter().enumerate() {
            let s = step(self.robot, &self.p, &x, Self::torque(*vj));
            x = s.x_next;
            sens.push(s);
            let (c, g) = node(j + 1, &x);
            f += c;
            node_grads.push(g);
        }
        if !f.is_finite() {
            return f64::INFINITY;
        }
        // The adjoint of the roll-out.
        let mut lambda = [0.0; 4];
        for j in (0..steps).rev() {
            for (l, g) in lambda.iter_mut().zip(node_grads[j]) {
                *l += g;
            }
            let s = &sens[j];
            grad[j] = (0..4).map(|i| s.b[i][0] * lambda[i]).sum::<f64>();
            let mut next = [0.0; 4];
            for (c, n) in next.iter_mut().enumerate() {
                *n = (0..4).map(|i| s.a[i][c] * lambda[i]).sum();
            }
            lambda = next;
        }
        for (g, vk) in grad.iter_mut().zip(v) {
            *g *= TORQUE_LIMIT * vk.cos();
        }
        f
    }

    /// The first time from which the roll-out of `v` stays above the line for `hold` steps
    /// with every limit check passed until then, on the simulator's plant itself (not the
    /// generated model).
    fn verified_crossing(&self, v: &[f64]) -> Option<f64> {
        let violated = |x: &State| self.limits.is_some_and(|l| l.violated(x));
        let mut heights = Vec::with_capacity(v.len() + 1);
        let mut x = self.x0;
        let mut first_violation = usize::MAX;
        for (j, vj) in v.iter().chain(std::iter::once(&0.0)).enumerate() {
            heights.push(self.plant.ee_height(&x));
            if violated(&x) {
                first_violation = j;
                break;
            }
            if j < v.len() {
                let mut tau = [0.0; 2];
                tau[self.robot.active_joint()] = Self::torque(*vj);
                x = self.plant.rk4_step(&x, tau, DT);
            }
        }
        let threshold = UPTIME_FRACTION * self.plant.upright_height();
        first_held(&heights, threshold, self.hold, first_violation).map(|j| j as f64 * DT)
    }
}

/// The first step `j` from which `heights` stay above `threshold` for `hold` more steps, all
/// of them before the step `bad_from` (a limit violation: a step may be above the line at
/// it, not after it).
fn first_held(heights: &[f64], threshold: f64, hold: usize, bad_from: usize) -> Option<usize> {
    let mut run_start = None;
    for (j, &h) in heights.iter().enumerate() {
        if h > threshold {
            let start = *run_start.get_or_insert(j);
            if j - start >= hold {
                // Here `j <= bad_from`: a touch may be at the violation, a hold must end before.
                return (hold == 0 || j < bad_from).then_some(start);
            }
        } else {
            run_start = None;
        }
        if j >= bad_from {
            return None;
        }
    }
    None
}

/// Minimises `f` from `x` with L-BFGS and a backtracking line search; returns the value.
fn lbfgs(f: impl Fn(&[f64], &mut [f64]) -> f64, x: &mut [f64], iterations: usize) -> f64 {
    let n = x.len();
    let mut g = vec![0.0; n];
    let mut value = f(x, &mut g);
    let mut history: Vec<(Vec<f64>, Vec<f64>, f64)> = Vec::with_capacity(MEMORY);
    let (mut trial, mut trial_g) = (vec![0.0; n], vec![0.0; n]);
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
    for _ in 0..iterations {
        // The two-loop recursion: d = -H g.
        let mut d: Vec<f64> = g.iter().map(|v| -v).collect();
        let mut alphas = Vec::with_capacity(history.len());
        for (s, y, rho) in history.iter().rev() {
            let a = rho * dot(s, &d);
            d.iter_mut().zip(y).for_each(|(di, yi)| *di -= a * yi);
            alphas.push(a);
        }
        if let Some((s, y, _)) = history.last() {
            let gamma = dot(s, y) / dot(y, y);
            d.iter_mut().for_each(|di| *di *= gamma);
        }
        for ((s, y, rho), a) in history.iter().zip(alphas.iter().rev()) {
            let b = rho * dot(y, &d);
            d.iter_mut().zip(s).for_each(|(di, si)| *di += (a - b) * si);
        }
        let mut slope = dot(&g, &d);
        if slope >= 0.0 {
            // Not a descent direction: steepest descent, forgetting the curvature pairs.
            history.clear();
            d = g.iter().map(|v| -v).collect();
            slope = -dot(&g, &g);
        }
        if slope > -1e-14 {
            break;
        }
        let mut step = if history.is_empty() {
            (1.0 / dot(&d, &d).sqrt()).min(1.0)
        } else {
            1.0
        };
        let mut accepted = false;
        for _ in 0..MAX_HALVINGS {
            trial
                .iter_mut()
                .zip(x.iter().zip(&d))
                .for_each(|(t, (xi, di))| *t = xi + step * di);
            let v = f(&trial, &mut trial_g);
            if v <= value + ARMIJO * step * slope {
                let s: Vec<f64> = trial.iter().zip(x.iter()).map(|(a, b)| a - b).collect();
                let y: Vec<f64> = trial_g.iter().zip(&g).map(|(a, b)| a - b).collect();
                let sy = dot(&s, &y);
                if sy > 1e-12 {
                    if history.len() == MEMORY {
                        history.remove(0);
                    }
                    history.push((s, y, 1.0 / sy));
                }
                x.copy_from_slice(&trial);
                g.copy_from_slice(&trial_g);
                value = v;
                accepted = true;
                break;
            }
            step *= 0.5;
        }
        if !accepted {
            break;
        }
    }
    value
}

/// The shortest time to the line found from `x0` on `stage`'s plant (and to stay above it
/// for `hold` s), or `None` within [`MAX_SWINGUP`], from fixed starts and the torques `guess`
/// (one per simulator step, for example a controller's own swing-up): the result is never
/// later than the guess's own. Deterministic.
pub fn fastest_to_line(
    robot: Robot,
    stage: Stage,
    x0: &State,
    guess: &[f64],
    hold: f64,
) -> Option<f64> {
    let found = search(robot, stage, x0, guess, steps_in(hold));
    if hold > 0.0 {
        return found;
    }
    // A swing-up held above the line also touches it, and the search for one sometimes finds
    // a faster touch than the touch's own (its objective spans the whole hold).
    let held = search(robot, stage, x0, guess, steps_in(TOUCH_ALSO_HELD));
    found.into_iter().chain(held).reduce(f64::min)
}

/// [`fastest_to_line`] for one hold of `hold` simulator steps.
fn search(robot: Robot, stage: Stage, x0: &State, guess: &[f64], hold: usize) -> Option<f64> {
    let problem = SwingUpProblem::new(robot, stage, *x0, hold);
    let plant = problem.plant;
    if hold == 0 && plant.ee_height(x0) > UPTIME_FRACTION * plant.upright_height() {
        return Some(0.0);
    }
    let longest = steps_in(MAX_SWINGUP) + hold;
    let guess = SwingUpProblem::variables(&guess[..guess.len().min(longest)]);
    // The guess's own crossing ends the search: nothing later is of use.
    let guessed = problem.verified_crossing(&guess);
    let max_steps = guessed.map_or(longest, |t| steps_in(t) + hold + 1);
    // The starts: the guess (afresh at each horizon), no torque, a constant push either way,
    // pushes alternating at several periods, and pseudo-random torques; each but the guess
    // carries its optimum to the next horizon.
    let push = (0.5f64).asin();
    let full = core::f64::consts::FRAC_PI_2;
    let alternating = |k: usize, period: usize, a: f64| {
        if (k / period).is_multiple_of(2) {
            a
        } else {
            -a
        }
    };
    let initial = |start: usize, k: usize| match start {
        0 => guess.get(k).copied().unwrap_or(0.0),
        1 => 0.0,
        2 => push,
        3 => -push,
        4 => alternating(k, 100, push),
        5 => alternating(k, 100, -push),
        6 => alternating(k, 50, full),
        7 => alternating(k, 50, -full),
        8 => alternating(k, 150, full),
        // Pseudo-random torques over the whole range: a fixed hash of the step and the start
        // (two primes), so that the bound is the same at every run.
        i => (((k * 7919 + i * 104_729) % 1000) as f64 / 1000.0 - 0.5) * 2.0 * full,
    };
    // The crossing of the start itself (the guess may be all there is) and of its optimum.
    let solve = |v: &mut Vec<f64>| {
        let before = problem.verified_crossing(v);
        lbfgs(|v, g| problem.objective(v, g), v, ITERATIONS);
        let after = problem.verified_crossing(v);
        before.into_iter().chain(after).reduce(f64::min)
    };
    let mut starts: Vec<Vec<f64>> = vec![vec![]; STARTS];
    let mut failed = hold;
    let mut horizon = hold + HORIZON_STRIDE;
    while horizon <= max_steps {
        let previous = starts.clone();
        let mut found: Option<f64> = None;
        for (i, v) in starts.iter_mut().enumerate() {
            let grown = if i == 0 { 0 } else { v.len() };
            v.truncate(grown);
            v.extend((grown..horizon).map(|k| initial(i, k)));
            if let Some(t) = solve(v) {
                found = Some(found.map_or(t, |b| b.min(t)));
            }
        }
        if let Some(mut best) = found {
            // Bisect between the last horizon without a crossing and this one, from the
            // starts of that horizon grown.
            let (mut lo, mut hi) = (failed, (steps_in(best) + hold).min(horizon));
            while lo + 1 < hi {
                let mid = (lo + hi) / 2;
                let crossing = previous.iter().enumerate().filter_map(|(i, v)| {
                    let mut v = v.clone();
                    v.resize(mid, 0.0);
                    let grown = if i == 0 {
                        0
                    } else {
                        previous[i].len().min(mid)
                    };
                    for (k, vk) in v.iter_mut().enumerate().skip(grown) {
                        *vk = initial(i, k);
                    }
                    solve(&mut v)
                });
                match crossing.reduce(f64::min) {
                    Some(t) => {
                        best = best.min(t);
                        hi = (steps_in(t) + hold).min(mid);
                    }
                    None => lo = mid,
                }
            }
            return Some(best);
        }
        failed = horizon;
        horizon += HORIZON_STRIDE;
    }
    guessed
}

/// A controller's own swing-up from `x0` on `stage`'s plant, without resets: its torques on
/// the active joint, one per simulator step, and its time to the line and to stay above it
/// for `hold` s (`None` if it did not within [`MAX_SWINGUP`] or broke a limit check first).
pub fn controller_swingup(
    controller: &mut dyn Controller,
    robot: Robot,
    stage: Stage,
    x0: &State,
    hold: f64,
) -> (Vec<f64>, Option<f64>) {
    let run = swingup_stage(controller, robot, stage, *x0, MAX_SWINGUP + hold);
    let threshold = UPTIME_FRACTION * stage.rules().plant.upright_height();
    let traj = &run.trajectory;
    // A limit violation starts a reset at once: the swing-up ends there.
    let first_reset = run
        .schedule
        .resets
        .first()
        .map_or(usize::MAX, |r| r.start_step);
    let to_line =
        first_held(&traj.ee_height, threshold, steps_in(hold), first_reset).map(|k| k as f64 * DT);
    let u = traj.u_cmd[..first_reset.min(traj.u_cmd.len())]
        .iter()
        .map(|u| u[robot.active_joint()])
        .collect();
    (u, to_line)
}

/// The bound for `robot` on `stage` with the reset schedule of `seed`, each swing-up also
/// started from the swing-up of a controller that `make` builds (and compared with it); with
/// `hold` > 0 a swing-up counts once the tip stays above the line that long.
pub fn seed_bound(
    robot: Robot,
    stage: Stage,
    seed: u64,
    hold: f64,
    make: &(dyn Fn() -> Result<Box<dyn Controller>, String> + Sync),
) -> Result<SeedBound, String> {
    let rules = stage.rules();
    // The PD stabiliser's own model is model 1.1 on either stage, as `--controller pd` runs it.
    let mut pd = PdStabiliser::new(MODEL_1_1, PdConfig::default())?;
    let run = compete_stage(&mut pd, robot, stage, seed);
    let threshold = UPTIME_FRACTION * rules.plant.upright_height();
    let h = &run.trajectory.ee_height;
    let n = h.len();
    let resets = &run.schedule.resets;
    let reset_up = resets
        .iter()
        .flat_map(|r| r.start_step..(r.start_step + r.steps).min(n))
        .filter(|&k| h[k] > threshold)
        .count() as f64
        * DT;
    // The controller's stretches: from the start or a reset's end to the next reset or the end.
    let starts = std::iter::once(0).chain(resets.iter().map(|r| r.start_step + r.steps));
    let ends = resets
        .iter()
        .map(|r| r.start_step)
        .chain(std::iter::once(n));
    let stretches: Vec<(usize, usize)> = starts.zip(ends).filter(|(s, e)| s < e).collect();
    let swingups = stretches
        .par_iter()
        .map(|&(s, e)| {
            let x0 = run.trajectory.x[s];
            let (guess, ours) = controller_swingup(make()?.as_mut(), robot, stage, &x0, hold);
            Ok(SwingUp {
                start: s as f64 * DT,
                x0,
                window: (e - s) as f64 * DT,
                to_line: fastest_to_line(robot, stage, &x0, &guess, hold),
                controller_to_line: ours,
                pd_to_line: h[s..e]
                    .iter()
                    .position(|&v| v > threshold)
                    .map(|k| k as f64 * DT),
            })
        })
        .collect::<Result<Vec<_>, String>>()?;
    let uptime = |t: fn(&SwingUp) -> Option<f64>| {
        reset_up
            + swingups
                .iter()
                .map(|s| t(s).map_or(0.0, |t| (s.window - t).max(0.0)))
                .sum::<f64>()
    };
    let uptime_s = uptime(|s| s.to_line);
    Ok(SeedBound {
        seed,
        hold,
        uptime_s,
        score: uptime_s / run.t_final,
        controller_score: uptime(|s| s.controller_to_line) / run.t_final,
        pd_score: run.score,
        swingups,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_objectives_gradient_is_its_derivative() {
        for (robot, hold) in [
            (Robot::Acrobot, 0),
            (Robot::Pendubot, 0),
            (Robot::Acrobot, 5),
        ] {
            // A roll-out fast enough to meet the speed penalty.
            let pr = SwingUpProblem::new(robot, Stage::Hardware, [0.4, -1.0, 15.0, -18.0], hold);
            let v: Vec<f64> = (0..12).map(|k| 0.3 * k as f64 - 1.5).collect();
            let mut g = vec![0.0; v.len()];
            pr.objective(&v, &mut g);
            let mut scratch = vec![0.0; v.len()];
            for k in 0..v.len() {
                let h = 1e-6;
                let (mut up, mut down) = (v.clone(), v.clone());
                up[k] += h;
                down[k] -= h;
                let fd = (pr.objective(&up, &mut scratch) - pr.objective(&down, &mut scratch))
                    / (2.0 * h);
                assert!(
                    (fd - g[k]).abs() <= 1e-5 * (1.0 + fd.abs()),
                    "{robot}, hold {hold}, step {k}: adjoint {} against difference {fd}",
                    g[k]
                );
            }
        }
    }

    #[test]
    fn a_swing_up_is_held_from_the_start_of_its_last_stretch_above_the_line() {
        let h = [0.0, 0.5, 0.0, 0.5, 0.5, 0.5, 0.0];
        assert_eq!(first_held(&h, 0.45, 0, usize::MAX), Some(1));
        assert_eq!(first_held(&h, 0.45, 2, usize::MAX), Some(3));
        assert_eq!(first_held(&h, 0.45, 3, usize::MAX), None);
        // A violation at a step ends the swing-up there: touching at it still counts.
        assert_eq!(first_held(&h, 0.45, 0, 1), Some(1));
        assert_eq!(first_held(&h, 0.45, 0, 0), None);
        assert_eq!(first_held(&h, 0.45, 2, 5), None);
        assert_eq!(first_held(&h, 0.45, 2, 6), Some(3));
    }

    #[test]
    fn lbfgs_minimises_a_valley() {
        // Rosenbrock's function, minimum 0 at (1, 1).
        let f = |x: &[f64], g: &mut [f64]| {
            let (a, b) = (x[0], x[1]);
            g[0] = -2.0 * (1.0 - a) - 400.0 * a * (b - a * a);
            g[1] = 200.0 * (b - a * a);
            (1.0 - a).powi(2) + 100.0 * (b - a * a).powi(2)
        };
        let mut x = [-1.2, 1.0];
        let v = lbfgs(f, &mut x, 200);
        assert!(v < 1e-10 && (x[0] - 1.0).abs() < 1e-5, "{v} at {x:?}");
    }

    #[test]
    fn a_state_above_the_line_needs_no_time() {
        let up = [core::f64::consts::PI, 0.0, 0.0, 0.0];
        assert_eq!(
            fastest_to_line(Robot::Acrobot, Stage::Hardware, &up, &[], 0.0),
            Some(0.0)
        );
    }

    #[test]
    fn the_pendubot_from_hanging_down_reaches_the_line_within_a_second() {
        let down = [0.0; 4];
        let t =
            fastest_to_line(Robot::Pendubot, Stage::Hardware, &down, &[], 0.0).expect("a swing-up");
        // Energy must be pumped in first: not at once (the fully actuated PD takes 0.48 s).
        assert!((0.3..1.0).contains(&t), "{t} s");
    }

    #[test]
    fn the_search_is_never_later_than_the_controllers_swing_up() {
        use crate::controller::StandardFactory;
        use crate::controller::{BudgetClock, ControllerFactory, ControllerKind, ControllerSpec};
        use crate::mpc_glue::Preset;
        let robot = Robot::Acrobot;
        let spec = ControllerSpec {
            kind: ControllerKind::Mpc,
            robot,
            solver: None,
            preset: Preset::Hardware,
            config_toml: None,
            clock: BudgetClock::Modelled,
        };
        let mut mpc = StandardFactory.build(&spec).unwrap();
        // A pose a reset may leave, at rest.
        let x0 = [2.0, -2.5, 0.0, 0.0];
        let (guess, ours) = controller_swingup(mpc.as_mut(), robot, Stage::Hardware, &x0, 0.0);
        let ours = ours.expect("the hardware preset swings up");
        let guessed = SwingUpProblem::new(robot, Stage::Hardware, x0, 0)
            .verified_crossing(&SwingUpProblem::variables(&guess));
        // The search verifies on the simulator's plant: the controller's torques cross where it did.
        assert_eq!(guessed, Some(ours));
        let found = fastest_to_line(robot, Stage::Hardware, &x0, &guess, 0.0).unwrap();
        assert!(found <= ours, "{found} s against the controller's {ours} s");
    }
}
