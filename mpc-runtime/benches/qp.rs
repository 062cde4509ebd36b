//! Time per solve of each QP solver on a representative N = 20, NX = 4, NU = 1 OCP-QP.
//! Run: `cargo bench -p mpc-runtime --features clarabel --bench qp`.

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

fn median_us(mut t: Vec<f64>) -> (f64, f64) {
    t.sort_by(|a, b| a.partial_cmp(b).unwrap());
    (t[t.len() / 2] * 1e6, t[t.len() * 99 / 100] * 1e6)
}

fn time<F: FnMut(usize)>(reps: usize, mut f: F) -> (f64, f64) {
    let mut t = Vec::with_capacity(reps);
    for i in 0..reps {
        let s = Instant::now();
        f(i);
        t.push(s.elapsed().as_secs_f64());
    }
    median_us(t)
}

fn report(name: &str, (med, p99): (f64, f64)) {
    println!("{name:<44} median {med:8.2} us   p99 {p99:8.2} us");
}

/// Extra width added to every bound of the random problem, so that a moderate number of bounds
/// is active (as in a swing-up with torque saturation).
const WIDEN: f64 = 0.3;

/// A representative problem: random dynamics near the identity, input bounds and state bounds,
/// some of them active.
fn problem() -> OcpQp<f64, NX, NU, N> {
    let mut rng = Rng::new(2024);
    let mut qp = random_qp::<NX, NU, N>(&mut rng, Kind::State, 1.0);
    for v in qp
        .lbu
        .as_flattened_mut()
        .iter_mut()
        .chain(qp.lbx.as_flattened_mut())
        .chain(&mut qp.lbx_n)
    {
        *v -= WIDEN;
    }
    for v in qp
        .ubu
        .as_flattened_mut()
        .iter_mut()
        .chain(qp.ubx.as_flattened_mut())
        .chain(&mut qp.ubx_n)
    {
        *v += WIDEN;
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

fn main() {
    let qp = problem();
    let settings = QpSettings::default();
    let mut warm = CondensingActiveSet::<f64, NX, NU, N, { N * NU }>::new(settings);
    bench_solver("active set (warm)", &mut warm, &qp);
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
