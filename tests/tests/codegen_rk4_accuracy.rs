//! Accuracy of the controller's discretisation: one RK4 step per 25 ms shooting interval
//! (`RK4_SUBSTEPS = 1`) against 10 substeps, over typical swing-up states.
//!
//! The competition and robustness controllers use the friction-free nominal model (model 1.1;
//! the robustness benchmark's nominal model 1.0 with `Ir = b = cf = 0` is the same): there one
//! step is asserted accurate. With model 1.0's Coulomb friction `cf atan(100 dq)` the dynamics
//! are stiff near `dq = 0` (`d F / d dq = 100 cf`, through `M^-1` an eigenvalue of ~1e3 /s, so
//! `h lambda` ~ 36 at h = 25 ms, beyond RK4's stability limit 2.8): 1, 2 and 4 substeps are
//! printed for it, not asserted.

use generated::{acrobot, pendubot, PendulumParams, TORQUE_LIMIT};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// The controller's shooting interval [s].
const DT: f64 = 0.025;
/// Substeps of the accurate reference.
const REFERENCE_SUBSTEPS: usize = 10;
/// Sampled states per robot.
const SAMPLES: usize = 2000;
/// Velocity range of a swing-up [rad/s].
const MAX_VELOCITY: f64 = 8.0;

/// The local error of one interval must be small against what the interval itself does, so that
/// the prediction error is well below one percent of the predicted motion: a bound on the 95th
/// percentile of `max_i |x1_i - x10_i| / max(max_i |x10_i - x_i|, 1e-3)`.
const RELATIVE_LOCAL_ERROR_P95: f64 = 1e-2;

type Step<'a> = &'a dyn Fn(&[f64; 4], f64, &[f64; 15], f64) -> [f64; 4];

/// Prints the error statistics of `n` substeps and returns the 95th percentile.
fn report(name: &str, model: &str, p: &[f64; 15], n: usize, rk4: Step) -> f64 {
    let mut rng = StdRng::seed_from_u64(0xACC);
    let mut rel = Vec::with_capacity(SAMPLES);
    let mut abs_err = [0.0f64; 4];
    for _ in 0..SAMPLES {
        let x = [
            rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI),
            rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI),
            rng.gen_range(-MAX_VELOCITY..MAX_VELOCITY),
            rng.gen_range(-MAX_VELOCITY..MAX_VELOCITY),
        ];
        let u = rng.gen_range(-TORQUE_LIMIT..TORQUE_LIMIT);
        let mut coarse = x;
        for _ in 0..n {
            coarse = rk4(&coarse, u, p, DT / n as f64);
        }
        let mut fine = x;
        for _ in 0..REFERENCE_SUBSTEPS {
            fine = rk4(&fine, u, p, DT / REFERENCE_SUBSTEPS as f64);
        }
        let err = (0..4)
            .map(|i| (coarse[i] - fine[i]).abs())
            .fold(0.0, f64::max);
        let motion = (0..4).map(|i| (fine[i] - x[i]).abs()).fold(1e-3, f64::max);
        rel.push(err / motion);
        for i in 0..4 {
            abs_err[i] = abs_err[i].max((coarse[i] - fine[i]).abs());
        }
    }
    rel.sort_by(f64::total_cmp);
    let (p50, p95, max) = (rel[SAMPLES / 2], rel[SAMPLES * 95 / 100], rel[SAMPLES - 1]);
    println!(
        "{name} model {model}: {n} vs {REFERENCE_SUBSTEPS} RK4 substeps over {DT} s: relative \
         local error median {p50:.2e}, p95 {p95:.2e}, max {max:.2e}; max abs error \
         (q1, q2, dq1, dq2) = ({:.1e}, {:.1e}, {:.1e}, {:.1e})",
        abs_err[0], abs_err[1], abs_err[2], abs_err[3]
    );
    p95
}

#[test]
fn one_rk4_step_per_interval_is_accurate_enough() {
    assert_eq!(acrobot::RK4_SUBSTEPS, 1);
    assert_eq!(pendubot::RK4_SUBSTEPS, 1);
    let a = |x: &[f64; 4], u: f64, p: &[f64; 15], dt: f64| acrobot::rk4(x, &[u], p, dt);
    let b = |x: &[f64; 4], u: f64, p: &[f64; 15], dt: f64| pendubot::rk4(x, &[u], p, dt);
    let robots: [(&str, Step); 2] = [("acrobot", &a), ("pendubot", &b)];
    let nominal = PendulumParams::<f64>::model_1_1().to_array();
    let friction = PendulumParams::<f64>::model_1_0().to_array();
    for (name, rk4) in robots {
        let p95 = report(name, "1.1", &nominal, 1, rk4);
        assert!(
            p95 <= RELATIVE_LOCAL_ERROR_P95,
            "{name} model 1.1: p95 {p95:e}"
        );
        for n in [1, 2, 4] {
            report(name, "1.0 (Coulomb friction)", &friction, n, rk4);
        }
    }
}
