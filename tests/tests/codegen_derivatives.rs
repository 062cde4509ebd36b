//! Every generated Jacobian agrees with central finite differences of the generated values, on
//! random states, inputs, interval lengths and parameter sets; the f32 instantiation agrees with
//! the f64 one.

use generated::{acrobot, pendubot, two_input, PendulumParams, NP};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Random samples per check.
const SAMPLES: usize = 200;
/// Relative error bound against finite differences (f64).
const FD_TOL: f64 = 1e-6;
/// Relative error bound of f32 against f64.
const F32_TOL: f64 = 1e-4;
/// Central-difference step, relative to `max(1, |z|)`.
const FD_STEP: f64 = 1e-6;

/// A random parameter set: every parameter of model 1.0 scaled by a factor in [0.7, 1.3], so
/// damping, Coulomb friction and motor inertia are all non-zero.
fn random_params(rng: &mut StdRng) -> [f64; NP] {
    PendulumParams::<f64>::model_1_0()
        .to_array()
        .map(|v| v * rng.gen_range(0.7..1.3))
}

fn random_state(rng: &mut StdRng) -> [f64; 4] {
    [
        rng.gen_range(-4.0..4.0),
        rng.gen_range(-4.0..4.0),
        rng.gen_range(-8.0..8.0),
        rng.gen_range(-8.0..8.0),
    ]
}

/// `|a - b| / max(|b|, 1)`.
fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1.0)
}

/// Central differences of `f` at `z` (column `j` = d f / d z_j).
fn fd_jacobian<const N: usize, const M: usize>(
    z: [f64; N],
    f: impl Fn(&[f64; N]) -> [f64; M],
) -> [[f64; N]; M] {
    let mut jac = [[0.0; N]; M];
    for j in 0..N {
        let h = FD_STEP * z[j].abs().max(1.0);
        let (mut zp, mut zm) = (z, z);
        zp[j] += h;
        zm[j] -= h;
        let (fp, fm) = (f(&zp), f(&zm));
        for i in 0..M {
            jac[i][j] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    jac
}

struct Worst(f64, String);

impl Worst {
    fn check(&mut self, got: f64, want: f64, what: impl FnOnce() -> String) {
        let e = rel(got, want);
        if e > self.0 || e.is_nan() {
            self.0 = if e.is_nan() { f64::INFINITY } else { e };
            self.1 = format!("{} (got {got}, want {want})", what());
        }
    }
    fn assert_below(&self, tol: f64, name: &str) {
        println!("{name}: worst relative error {:.3e} at {}", self.0, self.1);
        assert!(
            self.0 <= tol,
            "{name}: relative error {:.3e} > {tol:e} at {}",
            self.0,
            self.1
        );
    }
}

macro_rules! sensitivity_vs_fd {
    ($test:ident, $m:ident) => {
        #[test]
        fn $test() {
            const NU: usize = $m::NU;
            const NZ: usize = 4 + NU;
            let mut rng = StdRng::seed_from_u64(0x5EED_0001 + NU as u64);
            let (mut w_sa, mut w_sb, mut w_ja, mut w_jb) = (
                Worst(0.0, String::new()),
                Worst(0.0, String::new()),
                Worst(0.0, String::new()),
                Worst(0.0, String::new()),
            );
            for k in 0..SAMPLES {
                let p = random_params(&mut rng);
                let x = random_state(&mut rng);
                let u: [f64; NU] = core::array::from_fn(|_| rng.gen_range(-6.0..6.0));
                let dt = rng.gen_range(0.002..0.05);
                let mut z = [0.0; NZ];
                z[..4].copy_from_slice(&x);
                z[4..].copy_from_slice(&u);
                let split = |z: &[f64; NZ]| -> ([f64; 4], [f64; NU]) {
                    (
                        core::array::from_fn(|i| z[i]),
                        core::array::from_fn(|i| z[4 + i]),
                    )
                };
                // RK4 interval sensitivities.
                let s = $m::rk4_sensitivity(&x, &u, &p, dt);
                let xn = $m::rk4(&x, &u, &p, dt);
                for i in 0..4 {
                    assert_eq!(s.x_next[i], xn[i], "rk4_sensitivity.x_next equals rk4");
                }
                let fd = fd_jacobian(z, |z| {
                    let (x, u) = split(z);
                    $m::rk4(&x, &u, &p, dt)
                });
                // Continuous-time Jacobians.
                let (ja, jb) = $m::dynamics_jacobian(&x, &u, &p);
                let fdc = fd_jacobian(z, |z| {
                    let (x, u) = split(z);
                    $m::dynamics(&x, &u, &p)
                });
                for i in 0..4 {
                    for j in 0..4 {
                        w_sa.check(s.a[i][j], fd[i][j], || format!("sample {k} A[{i}][{j}]"));
                        w_ja.check(ja[i][j], fdc[i][j], || {
                            format!("sample {k} df/dx[{i}][{j}]")
                        });
                    }
                    for j in 0..NU {
                        w_sb.check(s.b[i][j], fd[i][4 + j], || {
                            format!("sample {k} B[{i}][{j}]")
                        });
                        w_jb.check(jb[i][j], fdc[i][4 + j], || {
                            format!("sample {k} df/du[{i}][{j}]")
                        });
                    }
                }
            }
            w_sa.assert_below(FD_TOL, concat!(stringify!($m), " rk4_sensitivity A"));
            w_sb.assert_below(FD_TOL, concat!(stringify!($m), " rk4_sensitivity B"));
            w_ja.assert_below(FD_TOL, concat!(stringify!($m), " dynamics_jacobian A"));
            w_jb.assert_below(FD_TOL, concat!(stringify!($m), " dynamics_jacobian B"));
        }
    };
}

sensitivity_vs_fd!(acrobot_sensitivities_match_finite_differences, acrobot);
sensitivity_vs_fd!(pendubot_sensitivities_match_finite_differences, pendubot);
sensitivity_vs_fd!(two_input_sensitivities_match_finite_differences, two_input);

type CostFn =
    fn(&[f64; 4], &[f64; 4], &[f64; 4], &[f64; NP]) -> mpc_runtime::StateQuadratic<f64, 4>;

/// The residual and its weights, written independently of the generator from the definitions.
fn residual(
    kind: usize,
    x: &[f64; 4],
    xr: &[f64; 4],
    w: &[f64; 4],
    p: &[f64; NP],
) -> (Vec<f64>, Vec<f64>) {
    match kind {
        0 => ((0..4).map(|i| x[i] - xr[i]).collect(), w.to_vec()),
        1 => (
            vec![
                x[0].sin() - xr[0].sin(),
                x[0].cos() - xr[0].cos(),
                x[1].sin() - xr[1].sin(),
                x[1].cos() - xr[1].cos(),
                x[2] - xr[2],
                x[3] - xr[3],
            ],
            vec![w[0], w[0], w[1], w[1], w[2], w[3]],
        ),
        _ => (
            vec![two_input::energy(x, p) - two_input::energy(xr, p)],
            vec![w[0]],
        ),
    }
}

#[test]
fn cost_gradients_and_gauss_newton_hessians_match_finite_differences() {
    let costs: [(&str, CostFn); 3] = [
        ("linear", two_input::state_cost_linear),
        ("embedding", two_input::state_cost_embedding),
        ("energy", two_input::state_cost_energy),
    ];
    for (kind, (name, cost)) in costs.iter().enumerate() {
        let mut rng = StdRng::seed_from_u64(0xC057 + kind as u64);
        let (mut wv, mut wg, mut wh) = (
            Worst(0.0, String::new()),
            Worst(0.0, String::new()),
            Worst(0.0, String::new()),
        );
        for k in 0..SAMPLES {
            let p = random_params(&mut rng);
            let x = random_state(&mut rng);
            let xr = random_state(&mut rng);
            let w: [f64; 4] = core::array::from_fn(|_| rng.gen_range(0.01..10.0));
            let q = cost(&x, &xr, &w, &p);
            // value = 1/2 r^T W r with the independently written residual.
            let (r, wr) = residual(kind, &x, &xr, &w, &p);
            let v: f64 = 0.5 * r.iter().zip(&wr).map(|(ri, wi)| wi * ri * ri).sum::<f64>();
            wv.check(q.value, v, || format!("sample {k} value"));
            // grad against finite differences of the value.
            let fd = fd_jacobian(x, |x| [cost(x, &xr, &w, &p).value]);
            for j in 0..4 {
                wg.check(q.grad[j], fd[0][j], || format!("sample {k} grad[{j}]"));
            }
            // hess = J^T W J with J the finite-difference Jacobian of the residual.
            let nr = r.len();
            let mut jr = vec![[0.0; 4]; nr];
            for j in 0..4 {
                let h = FD_STEP * x[j].abs().max(1.0);
                let (mut xp, mut xm) = (x, x);
                xp[j] += h;
                xm[j] -= h;
                let (rp, _) = residual(kind, &xp, &xr, &w, &p);
                let (rm, _) = residual(kind, &xm, &xr, &w, &p);
                for i in 0..nr {
                    jr[i][j] = (rp[i] - rm[i]) / (2.0 * h);
                }
            }
            for a in 0..4 {
                for b in 0..4 {
                    let want: f64 = (0..nr).map(|i| jr[i][a] * wr[i] * jr[i][b]).sum();
                    wh.check(q.hess[a][b], want, || format!("sample {k} hess[{a}][{b}]"));
                    assert_eq!(
                        q.hess[a][b], q.hess[b][a],
                        "the Gauss-Newton Hessian is symmetric"
                    );
                }
            }
        }
        wv.assert_below(1e-12, &format!("{name} value"));
        wg.assert_below(FD_TOL, &format!("{name} grad"));
        wh.assert_below(FD_TOL, &format!("{name} Gauss-Newton hess"));
    }
}

/// Norm-wise relative error of one output block (a vector or matrix, flattened):
/// `max_i |a32_i - a64_i| / max(max_i |a64_i|, 1)`. Entries that are small only through
/// cancellation of much larger terms (e.g. in `A` with entries up to ~1e3) cannot be accurate
/// element-wise in f32 (epsilon 6e-8 times the size of the cancelled terms), so the error is
/// measured against the scale of the block.
fn f32_check(w: &mut Worst, a32: &[f32], a64: &[f64], what: &str) {
    let scale = a64.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    let (mut worst, mut at) = (0.0f64, 0);
    for (i, (a, b)) in a32.iter().zip(a64).enumerate() {
        let e = (f64::from(*a) - b).abs() / scale;
        if e > worst || e.is_nan() {
            (worst, at) = (if e.is_nan() { f64::INFINITY } else { e }, i);
        }
    }
    if worst > w.0 {
        w.0 = worst;
        w.1 = format!(
            "{what}[{at}] (got {}, want {}, block scale {scale})",
            a32[at], a64[at]
        );
    }
}

/// f32 against f64, on all outputs. The f64 reference is evaluated at the f32-rounded inputs, so
/// the comparison measures the arithmetic of the emitted code, not the conditioning of the model
/// with respect to its inputs (rounding `x` to f32 alone moves `A` by up to ~4e-4 near zero
/// velocity, where the curvature of `cf atan(100 dq)` is ~1e3). With `coulomb = false` the
/// parameters are of the model-1.0 family with `cf = 0`.
macro_rules! f32_vs_f64 {
    ($test:ident, $m:ident, $coulomb:expr) => {
        #[test]
        fn $test() {
            const NU: usize = $m::NU;
            let mut rng = StdRng::seed_from_u64(0xF32 + NU as u64 + 16 * u64::from($coulomb));
            let mut worst = Worst(0.0, String::new());
            for k in 0..SAMPLES {
                let mut p = random_params(&mut rng);
                if !$coulomb {
                    p[10] = 0.0;
                    p[11] = 0.0;
                }
                // Typical controller states (angles of a swing-up, moderate velocities).
                let x = random_state(&mut rng);
                let xr = random_state(&mut rng);
                let u: [f64; NU] = core::array::from_fn(|_| rng.gen_range(-6.0..6.0));
                let w: [f64; 4] = core::array::from_fn(|_| rng.gen_range(0.01..10.0));
                let dt = 0.025;
                let (p32, x32, xr32, w32): ([f32; NP], [f32; 4], [f32; 4], [f32; 4]) = (
                    p.map(|a| a as f32),
                    x.map(|a| a as f32),
                    xr.map(|a| a as f32),
                    w.map(|a| a as f32),
                );
                let u32_: [f32; NU] = u.map(|a| a as f32);
                // The f64 reference is evaluated at the same (f32-rounded) inputs.
                let (p, x, xr, w, u) = (
                    p32.map(f64::from),
                    x32.map(f64::from),
                    xr32.map(f64::from),
                    w32.map(f64::from),
                    u32_.map(f64::from),
                );
                let tag = |s: &str| format!("sample {k} {s}");
                f32_check(
                    &mut worst,
                    &$m::dynamics(&x32, &u32_, &p32),
                    &$m::dynamics(&x, &u, &p),
                    &tag("f"),
                );
                let s32 = $m::rk4_sensitivity(&x32, &u32_, &p32, dt as f32);
                let s64 = $m::rk4_sensitivity(&x, &u, &p, dt);
                f32_check(&mut worst, &s32.x_next, &s64.x_next, &tag("x_next"));
                f32_check(
                    &mut worst,
                    s32.a.as_flattened(),
                    s64.a.as_flattened(),
                    &tag("A"),
                );
                f32_check(
                    &mut worst,
                    s32.b.as_flattened(),
                    s64.b.as_flattened(),
                    &tag("B"),
                );
                f32_check(
                    &mut worst,
                    &[$m::energy(&x32, &p32)],
                    &[$m::energy(&x, &p)],
                    &tag("energy"),
                );
                f32_check(
                    &mut worst,
                    &$m::end_effector(&x32, &p32),
                    &$m::end_effector(&x, &p),
                    &tag("ee"),
                );
                for (n, q32, q64) in [
                    (
                        "linear",
                        $m::state_cost_linear(&x32, &xr32, &w32, &p32),
                        $m::state_cost_linear(&x, &xr, &w, &p),
                    ),
                    (
                        "embedding",
                        $m::state_cost_embedding(&x32, &xr32, &w32, &p32),
                        $m::state_cost_embedding(&x, &xr, &w, &p),
                    ),
                    (
                        "energy",
                        $m::state_cost_energy(&x32, &xr32, &w32, &p32),
                        $m::state_cost_energy(&x, &xr, &w, &p),
                    ),
                ] {
                    f32_check(&mut worst, &[q32.value], &[q64.value], &tag(n));
                    f32_check(&mut worst, &q32.grad, &q64.grad, &tag(n));
                    f32_check(
                        &mut worst,
                        q32.hess.as_flattened(),
                        q64.hess.as_flattened(),
                        &tag(n),
                    );
                }
            }
            worst.assert_below(F32_TOL, stringify!($test));
        }
    };
}

f32_vs_f64!(acrobot_f32_agrees_with_f64, acrobot, false);
f32_vs_f64!(pendubot_f32_agrees_with_f64, pendubot, false);
f32_vs_f64!(two_input_f32_agrees_with_f64, two_input, false);
f32_vs_f64!(acrobot_f32_agrees_with_f64_coulomb, acrobot, true);
f32_vs_f64!(pendubot_f32_agrees_with_f64_coulomb, pendubot, true);
f32_vs_f64!(two_input_f32_agrees_with_f64_coulomb, two_input, true);
