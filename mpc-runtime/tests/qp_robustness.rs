//! Never a panic, never a non-finite "solved" answer: random problems with wild values (NaN,
//! infinities, huge and tiny numbers) injected into random data fields, for every solver.

mod qp_common;

use mpc_runtime::qp::{CondensingActiveSet, RiccatiIpm};
use mpc_runtime::{IpmMode, OcpQp, OcpQpSolution, OcpQpSolver, QpSettings, QpStatus};
use qp_common::*;

/// Values injected into the data.
const WILD: [f64; 8] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e300,
    -1e300,
    1e-300,
    1e30,
    0.0,
];
/// Problems per solver.
const CASES: usize = 300;

/// Overwrites one random entry of one random field of `qp` with a wild value.
fn inject<const N: usize>(qp: &mut OcpQp<f64, 4, 1, N>, rng: &mut Rng) {
    let v = WILD[(rng.next_u64() % WILD.len() as u64) as usize];
    let field = rng.next_u64() % 14;
    let pick = |rng: &mut Rng, n: usize| (rng.next_u64() % n as u64) as usize;
    let s: &mut [f64] = match field {
        0 => qp.a.as_flattened_mut().as_flattened_mut(),
        1 => qp.b.as_flattened_mut().as_flattened_mut(),
        2 => qp.c.as_flattened_mut(),
        3 => qp.q_mat.as_flattened_mut().as_flattened_mut(),
        4 => qp.s_mat.as_flattened_mut().as_flattened_mut(),
        5 => qp.r_mat.as_flattened_mut().as_flattened_mut(),
        6 => qp.q_vec.as_flattened_mut(),
        7 => qp.r_vec.as_flattened_mut(),
        8 => qp.q_mat_n.as_flattened_mut(),
        9 => qp.lbu.as_flattened_mut(),
        10 => qp.ubx.as_flattened_mut(),
        11 => &mut qp.x0,
        12 => std::slice::from_mut(&mut qp.soft_quadratic),
        _ => std::slice::from_mut(&mut qp.soft_linear),
    };
    let i = pick(rng, s.len());
    s[i] = v;
}

fn check<S: OcpQpSolver<f64, 4, 1, 20>>(solver: &mut S, seed: u64) -> [usize; 5] {
    let mut rng = Rng::new(seed);
    let mut counts = [0; 5];
    for case in 0..CASES {
        let kind = [Kind::Box, Kind::State, Kind::Soft][case % 3];
        let mut qp: OcpQp<f64, 4, 1, 20> = random_qp(&mut rng, kind, 2.0);
        for _ in 0..1 + case % 3 {
            inject(&mut qp, &mut rng);
        }
        let mut sol = OcpQpSolution::new();
        let status = solver.solve(&qp, &mut sol);
        if status == QpStatus::Solved {
            assert!(
                sol.u.as_flattened().iter().all(|u| u.is_finite()),
                "case {case}: solved with a non-finite input"
            );
        }
        counts[match status {
            QpStatus::Solved => 0,
            QpStatus::MaxIterations => 1,
            QpStatus::Infeasible => 2,
            QpStatus::NumericalFailure => 3,
            QpStatus::NonFiniteData => 4,
            // NZ = 100 holds every soft row of these problems (4 states on 20 nodes).
            QpStatus::SlackCapacity => panic!("case {case}: more soft rows than slacks"),
            // `solve` has no deadline.
            QpStatus::Timeout => panic!("case {case}: timed out without a deadline"),
        }] += 1;
        // A NaN anywhere but in a bound is always reported as such.
        let nan_data =
            qp.a.as_flattened()
                .as_flattened()
                .iter()
                .any(|v| v.is_nan())
                || qp
                    .q_mat
                    .as_flattened()
                    .as_flattened()
                    .iter()
                    .any(|v| v.is_nan())
                || qp.x0.iter().any(|v| v.is_nan());
        if nan_data {
            assert_eq!(status, QpStatus::NonFiniteData, "case {case}");
        }
        // The solver still works on clean data afterwards.
        let clean: OcpQp<f64, 4, 1, 20> = random_qp(&mut Rng::new(case as u64), Kind::Box, 1.0);
        assert_eq!(
            solver.solve(&clean, &mut sol),
            QpStatus::Solved,
            "case {case} recovery"
        );
    }
    counts
}

#[test]
fn active_set_survives_wild_data() {
    let mut solver = CondensingActiveSet::<f64, 4, 1, 20, 100>::new(QpSettings::default());
    let counts = check(&mut solver, 1);
    println!("solved, max iter, infeasible, numerical, non-finite: {counts:?}");
    assert!(counts[4] > 0 && counts[0] > 0);
}

#[test]
fn interior_point_survives_wild_data() {
    for (mode, block) in [
        (IpmMode::Robust, 1),
        (IpmMode::Speed, 5),
        (IpmMode::Robust, 20),
    ] {
        let settings = QpSettings {
            mode,
            ..QpSettings::default()
        };
        let mut solver = RiccatiIpm::<f64, 4, 1, 20>::new(settings, block);
        let counts = check(&mut solver, 2 + block as u64);
        println!("{mode:?} block {block}: solved, max iter, infeasible, numerical, non-finite: {counts:?}");
        assert!(counts[4] > 0 && counts[0] > 0);
    }
}
