//! Time per solve of each QP solver on a representative N = 20, NX = 4, NU = 1 OCP-QP.
//! Run: `cargo bench -p mpc-runtime --features clarabel --bench qp` (`-- --active-set-only`: only
//! the active-set solver, hard and soft bounds).

#[path = "../tests/qp_common/mod.rs"]
mod qp_common;

use std::hint::black_box;
use std::time::Instant;

#[cfg(feature = "clarabel")]
use mpc_runtime::qp::ClarabelOcpQp;
use mpc_runtime::qp::{CondensingActiveSet, RiccatiIpm};
use mpc_runtime::{IpmMode, OcpQp, OcpQpSolution, OcpQpSolver, QpSettings};
use qp_common::{active_count, random_qp, Kind, Rng};

const N: usize = 20;
const NX: usize = 4;
const NU: usize = 1;
/// Repetitions per measured quantity.
const REPS: usize = 2000;
/// Relative size of the x0 perturbation between RTI-like feedbacks.
const X0_STEP: f64 = 0.01;

/// Median, p99 and minimum in microseconds.
fn stats_us(mut t: Vec<f64>) -> (f64, f64, f64) {
    t.sort_by(|a, b| a.partial_cmp(b).unwrap());
    (
        t[t.len() / 2] * 1e6,
        t[t.len() * 99 / 100] * 1e6,
        t[0] * 1e6,
    )
}

fn time<F: FnMut(usize)>(reps: usize, mut f: F) -> (f64, f64, f64) {
    let mut t = Vec::with_capacity(reps);
    for i in 0..reps {
        let s = Instant::now();
        f(i);
        t.push(s.elapsed().as_secs_f64());
    }
    stats_us(t)
}

fn report(name: &str, (med, p99, min): (f64, f64, f64)) {
    println!("{name:<48} median {med:8.2} us   p99 {p99:8.2} us   min {min:8.2} us");
}

/// Velocity-like states (the double pendulum's `dq1`, `dq2`) that carry state bounds.
const BOUNDED_STATES: [usize; 2] = [2, 3];
/// Input bound (symmetric).
const U_MAX: f64 = 1.5;
/// Margin of the state bounds around the reference trajectory.
const STATE_MARGIN: f64 = 0.5;

/// A representative problem: random dynamics near the identity, input bounds around a random
/// reference (several of them active, like torque saturation in a swing-up) and bounds on two
/// "velocity" states at every node.
fn problem() -> OcpQp<f64, NX, NU, N> {
    let mut rng = Rng::new(2024);
    let mut qp = random_qp::<NX, NU, N>(&mut rng, Kind::Box, 1.0);
    let mut x = qp.x0;
    for k in 0..N {
        qp.lbu[k] = [-U_MAX; NU];
        qp.ubu[k] = [U_MAX; NU];
        // Place the state bounds around the trajectory of zero input.
        let u = [0.0; NU];
        let mut nx = [0.0; NX];
        for i in 0..NX {
            nx[i] = qp.c[k][i]
                + (0..NX).map(|j| qp.a[k][i][j] * x[j]).sum::<f64>()
                + (0..NU).map(|r| qp.b[k][i][r] * u[r]).sum::<f64>();
        }
        x = nx;
        let (lb, ub) = if k + 1 < N {
            (&mut qp.lbx[k + 1], &mut qp.ubx[k + 1])
        } else {
            (&mut qp.lbx_n, &mut qp.ubx_n)
        };
        for i in BOUNDED_STATES {
            lb[i] = x[i] - STATE_MARGIN;
            ub[i] = x[i] + STATE_MARGIN;
        }
    }
    qp
}

fn bench_solver<S: OcpQpSolver<f64, NX, NU, N>>(
    name: &str,
    solver: &mut S,
    qp: &OcpQp<f64, NX, NU, N>,
) {
    let mut sol = OcpQpSolution::new();
    let status = solver.solve(qp, &mut sol);
    println!(
        "{name}: status {status:?}, {} iterations, {} active bounds",
        sol.iterations,
        active_count(&sol)
    );
    report(
        &format!("{name} prepare"),
        time(REPS, |_| {
            black_box(solver.prepare(black_box(qp)).ok());
        }),
    );
    let mut x0s = Vec::new();
    for i in 0..REPS {
        let mut x0 = qp.x0;
        x0[i % NX] += X0_STEP * ((i % 7) as f64 - 3.0);
        x0s.push(x0);
    }
    let _ = solver.prepare(qp);
    report(
        &format!("{name} feedback (varying x0)"),
        time(REPS, |i| {
            black_box(solver.feedback(qp, black_box(&x0s[i]), &mut sol));
        }),
    );
    report(
        &format!("{name} solve"),
        time(REPS, |_| {
            black_box(solver.solve(black_box(qp), &mut sol));
        }),
    );
}

/// L1 and L2 penalties of the soft variant's slacks (the order of the tuned presets' penalties).
const SOFT_LINEAR: f64 = 10.0;
const SOFT_QUADRATIC: f64 = 100.0;

/// How far the soft variant shifts its state bounds up, in units of `STATE_MARGIN`.
const SOFT_SHIFT: f64 = 1.5;

/// [`problem`] with its state bounds soft and shifted up by `SOFT_SHIFT * STATE_MARGIN`, so that
/// the zero-input trajectory violates them (slacks active, as in a fast swing-up).
fn soft_problem() -> OcpQp<f64, NX, NU, N> {
    let mut qp = problem();
    let shift = SOFT_SHIFT * STATE_MARGIN;
    for i in BOUNDED_STATES {
        qp.soft[i] = true;
        for k in 1..N {
            qp.lbx[k][i] += shift;
            qp.ubx[k][i] += shift;
        }
        qp.lbx_n[i] += shift;
        qp.ubx_n[i] += shift;
    }
    qp.soft_linear = SOFT_LINEAR;
    qp.soft_quadratic = SOFT_QUADRATIC;
    qp
}

fn main() {
    let qp = problem();
    let settings = QpSettings::default();
    let mut warm = CondensingActiveSet::<f64, NX, NU, N, { N * NU }>::new(settings);
    bench_solver("active set (warm)", &mut warm, &qp);
    let soft = soft_problem();
    let mut warm_soft = CondensingActiveSet::<f64, NX, NU, N, { N * NU + 2 * N }>::new(settings);
    bench_solver("active set (warm, soft bounds)", &mut warm_soft, &soft);
    if std::env::args().any(|a| a == "--active-set-only") {
        return;
    }
    let mut cold = CondensingActiveSet::<f64, NX, NU, N, { N * NU }>::new(settings);
    cold.warm_start = false;
    bench_solver("active set (cold)", &mut cold, &qp);
    for block in [1, 5, N] {
        for mode in [IpmMode::Speed, IpmMode::Robust] {
            let mut ipm = RiccatiIpm::<f64, NX, NU, N>::new(QpSettings { mode, ..settings }, block);
            bench_solver(
                &format!("riccati ipm (block {block}, {mode:?})"),
                &mut ipm,
                &qp,
            );
            println!(
                "  polish: {} attempt(s), {} refinement steps in the last",
                ipm.polish_attempts(),
                ipm.polish_iterations()
            );
        }
    }
    #[cfg(feature = "clarabel")]
    {
        let mut cl = ClarabelOcpQp::new(1e-8);
        let mut sol = OcpQpSolution::new();
        let status = cl.solve(&qp, &mut sol);
        println!("clarabel: status {status:?}, {} iterations", sol.iterations);
        report(
            "clarabel solve",
            time(200, |_| {
                black_box(cl.solve(black_box(&qp), &mut sol));
            }),
        );
    }
}
