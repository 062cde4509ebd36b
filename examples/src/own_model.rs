//! Models of other shapes than the double pendulum, compiled from `models/` by `build.rs`
//! through `mpc-codegen`'s public API (the README's "Your own model"), and what their examples
//! share: an SQP-RTI closed loop and its plot.

use std::path::{Path, PathBuf};

use mpc_runtime::controller::{ControlStatus, Mpc, MpcSettings, NoHooks};
use mpc_runtime::nlp::sqp::{SqpSettings, SqpSolver};
use mpc_runtime::nlp::{NoClock, OcpDefinition};
use mpc_runtime::{CondensingActiveSet, OcpModel, QpSettings};
use plotters::prelude::*;

use crate::plots::{ensure_font, fmt_tick};

/// The cart-pole (`models/cartpole.rs`) and its swing-up task (`docs/own-models.md` §1).
pub mod cartpole {
    mpc_runtime::include_model!("cartpole");

    use mpc_runtime::nlp::OcpDefinition;

    /// `p = [m_cart, m_pole, l, g]` (kg, kg, m, m/s^2).
    pub const PARAMS: [f64; NP] = [1.0, 0.1, 0.8, 9.81];
    /// Control interval and shooting interval (s).
    pub const CONTROL_DT: f64 = 0.05;
    /// Shooting intervals over the horizon (1 s).
    pub const INTERVALS: usize = 20;
    /// The start: hanging at rest at the track's centre.
    pub const START: [f64; NX] = [0.0, core::f64::consts::PI, 0.0, 0.0];
    /// Control intervals of the example's closed loop (10 s).
    pub const STEPS: usize = 200;
    /// Largest force on the cart (N).
    pub const FORCE_LIMIT: f64 = 80.0;
    /// The track: `|p|` at most this (m), a hard state bound.
    pub const TRACK_LIMIT: f64 = 1.0;
    /// Stage weights on `(p, theta, v, omega)`.
    pub const STAGE_WEIGHTS: [f64; NX] = [10.0, 10.0, 0.1, 0.1];
    /// Terminal weights.
    pub const TERMINAL_WEIGHTS: [f64; NX] = [100.0, 100.0, 1.0, 1.0];
    /// Input weight.
    pub const INPUT_WEIGHT: f64 = 1e-3;

    /// The swing-up problem over `N` intervals of [`CONTROL_DT`]: upright at the track's
    /// centre, force and track bounds.
    pub fn swing_up<const N: usize>() -> OcpDefinition<f64, NX, NU, N> {
        let mut def = OcpDefinition::new(CONTROL_DT * N as f64);
        def.q = STAGE_WEIGHTS;
        def.q_terminal = TERMINAL_WEIGHTS;
        def.r = [INPUT_WEIGHT];
        def.set_input_bounds([-FORCE_LIMIT], [FORCE_LIMIT]);
        let inf = f64::INFINITY;
        let track = [TRACK_LIMIT, inf, inf, inf];
        def.set_state_bounds(track.map(|b| -b), track, true);
        def
    }
}

/// The unicycle with a round obstacle (`models/unicycle.rs`) and its parking task
/// (`docs/own-models.md` §2).
pub mod unicycle {
    mpc_runtime::include_model!("unicycle");

    use mpc_runtime::nlp::OcpDefinition;

    /// The obstacle's centre (m) and the input weights: `p = [ox, oy, r_speed, r_turn]`. The
    /// centre lies just below the straight path the unicycle takes without the constraint
    /// (from [`START`] to the origin).
    pub const PARAMS: [f64; NP] = [-1.0, 0.45, INPUT_WEIGHTS[0], INPUT_WEIGHTS[1]];
    /// The obstacle's radius (m).
    pub const OBSTACLE_RADIUS: f64 = 0.25;
    /// L1 penalty of the obstacle's slack: above every multiplier the constraint needs, so that
    /// the soft constraint holds exactly whenever it can (an exact penalty).
    pub const OBSTACLE_PENALTY_L1: f64 = 1e3;
    /// L2 penalty of the obstacle's slack.
    pub const OBSTACLE_PENALTY_L2: f64 = 1e3;
    /// Control interval and shooting interval (s).
    pub const CONTROL_DT: f64 = 0.1;
    /// Shooting intervals over the horizon (3 s).
    pub const INTERVALS: usize = 30;
    /// The start: 2 m behind and 1 m beside the parking pose, heading along `+x`.
    pub const START: [f64; NX] = [-2.0, 1.0, 0.0];
    /// Control intervals of the example's closed loop (15 s).
    pub const STEPS: usize = 150;
    /// Largest speed (m/s) and turn rate (rad/s).
    pub const INPUT_LIMITS: [f64; NU] = [1.0, 2.0];
    /// The corridor: `py` between these (m), a hard state bound.
    pub const CORRIDOR: [f64; 2] = [-0.5, 1.2];
    /// Stage weights on `(px, py, heading)`.
    pub const STAGE_WEIGHTS: [f64; NX] = [10.0, 10.0, 1.0];
    /// Terminal weights.
    pub const TERMINAL_WEIGHTS: [f64; NX] = [100.0, 100.0, 10.0];
    /// Input weights.
    pub const INPUT_WEIGHTS: [f64; NU] = [0.1, 0.1];

    /// Parking at the origin, heading along `+x`, over `N` intervals of [`CONTROL_DT`], around
    /// the obstacle (a soft path constraint `h >= radius^2` on every stage).
    pub fn parking<const N: usize>() -> OcpDefinition<f64, NX, NU, N, NH> {
        let mut def = parking_anywhere::<N, NH>();
        def.set_path_bounds([OBSTACLE_RADIUS * OBSTACLE_RADIUS], [f64::INFINITY]);
        def.soft_h = [true];
        def.soft_linear = OBSTACLE_PENALTY_L1;
        def.soft_quadratic = OBSTACLE_PENALTY_L2;
        def
    }

    /// The smallest distance of a closed-loop run's states from the obstacle's centre (m).
    pub fn clearance(run: &super::ClosedLoop<NX, NU>) -> f64 {
        run.x
            .iter()
            .map(|x| obstacle(x, &[0.0; NU], &PARAMS)[0].sqrt())
            .fold(f64::INFINITY, f64::min)
    }

    /// The same parking problem without the obstacle (`NC = 0`: the model's path constraint is
    /// not asked for), the run that shows what the constraint changes.
    pub fn parking_ignoring_obstacle<const N: usize>() -> OcpDefinition<f64, NX, NU, N> {
        parking_anywhere::<N, 0>()
    }

    fn parking_anywhere<const N: usize, const NC: usize>() -> OcpDefinition<f64, NX, NU, N, NC> {
        let mut def = OcpDefinition::new(CONTROL_DT * N as f64);
        def.q = STAGE_WEIGHTS;
        def.q_terminal = TERMINAL_WEIGHTS;
        def.r = INPUT_WEIGHTS;
        def.set_input_bounds(INPUT_LIMITS.map(|l| -l), INPUT_LIMITS);
        let inf = f64::INFINITY;
        def.set_state_bounds([-inf, CORRIDOR[0], -inf], [inf, CORRIDOR[1], inf], true);
        def
    }
}

/// Plant integration steps per control interval (the plant is the model itself, integrated
/// finer than the controller's shooting intervals).
const PLANT_SUBSTEPS: usize = 10;

/// SQP iterations of the warm start before the first control interval.
const WARM_START_ITERATIONS: u32 = 50;

/// A gap of this many control intervals between two calls restarts the controller.
const MISSED_INTERVALS: f64 = 5.0;

/// One closed-loop run: the time, state and applied input of every control interval.
#[derive(Clone, Debug)]
pub struct ClosedLoop<const NX: usize, const NU: usize> {
    /// Time at the start of each interval (s), and at the end of the last one.
    pub t: Vec<f64>,
    /// The state at each time in `t`.
    pub x: Vec<[f64; NX]>,
    /// The input applied over each interval.
    pub u: Vec<[f64; NU]>,
    /// Control intervals whose solve failed (the stored plan's next input, or zero, was applied).
    pub failed: usize,
}

/// Runs `steps` control intervals of length `dt` from `x0` through the generic MPC controller
/// ([`Mpc`]) with SQP-RTI: a full SQP solve first (its warm start), then one real-time
/// iteration per interval, whose preparation (after the input is handed out) moves the iterate
/// one interval ahead. `NZ` is the dense QP's size (`mpc_runtime::qp::dense_variables`), `NC` the path constraints
/// per stage of `def`.
pub fn rti_closed_loop<
    M,
    const NX: usize,
    const NU: usize,
    const N: usize,
    const NZ: usize,
    const NC: usize,
>(
    model: &M,
    def: &OcpDefinition<f64, NX, NU, N, NC>,
    x0: [f64; NX],
    dt: f64,
    steps: usize,
) -> ClosedLoop<NX, NU>
where
    M: OcpModel<f64, NX, NU> + Clone,
{
    let settings = SqpSettings {
        nlp_max_iter: WARM_START_ITERATIONS,
        ..SqpSettings::default()
    };
    let qp = CondensingActiveSet::<f64, NX, NU, N, NZ, NC>::new(QpSettings::default());
    let schedule = MpcSettings {
        mpc_cycle_dt: dt,
        jump_after: MISSED_INTERVALS * dt,
        real_time_iteration: true,
        warm_start: true,
        fallback_on_solver_fail: true,
    };
    let mut mpc = Mpc::new(
        schedule,
        model.clone(),
        def.clone(),
        SqpSolver::new(settings, qp),
    );
    let mut run = ClosedLoop {
        t: vec![0.0],
        x: vec![x0],
        u: Vec::with_capacity(steps),
        failed: 0,
    };
    let mut x = x0;
    for k in 0..steps {
        let u = mpc.step(&x, k as f64 * dt, false, &NoClock, &NoHooks);
        if !matches!(mpc.last_status(), ControlStatus::Solved(_)) {
            run.failed += 1;
        }
        mpc.prepare(&NoClock);
        let h = dt / PLANT_SUBSTEPS as f64;
        for _ in 0..PLANT_SUBSTEPS {
            x = model.discrete(&x, &u, h);
        }
        run.t.push((k + 1) as f64 * dt);
        run.x.push(x);
        run.u.push(u);
    }
    run
}

const COLOURS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// Where the examples write their plots.
pub const OUT_DIR: &str = "out";

/// `out/<name>.png`, the directory created.
pub fn out_path(name: &str) -> Result<PathBuf, String> {
    std::fs::create_dir_all(OUT_DIR).map_err(|e| format!("creating {OUT_DIR}/: {e}"))?;
    Ok(Path::new(OUT_DIR).join(format!("{name}.png")))
}

/// Plots every state and input of `run` over time, one panel each, into a PNG at `path`.
pub fn plot_closed_loop<const NX: usize, const NU: usize>(
    path: &Path,
    title: &str,
    state_names: &[&str; NX],
    input_names: &[&str; NU],
    run: &ClosedLoop<NX, NU>,
) -> Result<(), String> {
    ensure_font()?;
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let root = BitMapBackend::new(path, (1000, 220 * (NX + NU) as u32 + 40)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| err(&e))?;
    let panels = root.split_evenly((NX + NU, 1));
    let t_end = run.t.last().copied().unwrap_or(1.0);
    for (j, area) in panels.iter().enumerate() {
        let (name, pts): (&str, Vec<(f64, f64)>) = if j < NX {
            let p = run.t.iter().zip(&run.x).map(|(&t, x)| (t, x[j])).collect();
            (state_names[j], p)
        } else {
            let i = j - NX;
            let p = run.t.iter().zip(&run.u).map(|(&t, u)| (t, u[i])).collect();
            (input_names[i], p)
        };
        let (lo, hi) = pts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
                (l.min(p.1), h.max(p.1))
            });
        let pad = ((hi - lo) * 0.05).max(0.05);
        let mut chart = ChartBuilder::on(area)
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .y_desc(name)
            .x_label_formatter(&fmt_tick)
            .y_label_formatter(&fmt_tick)
            .light_line_style(WHITE.mix(0.0))
            .draw()
            .map_err(|e| err(&e))?;
        let colour = COLOURS[j % COLOURS.len()];
        chart
            .draw_series(LineSeries::new(pts, colour.stroke_width(2)))
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}
