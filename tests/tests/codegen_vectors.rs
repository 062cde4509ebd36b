//! The generated model reproduces the test vectors of `docs/model.md` §7 (reference implementation,
//! both joints driven, `B = I`, i.e. the `two_input` module).

use generated::{acrobot, pendubot, two_input, PendulumParams};

/// Test-vector tolerance for values printed with full f64 precision.
const TOL: f64 = 1e-12;

const X: [f64; 4] = [0.3, -0.7, 1.1, -2.0];
const U: [f64; 2] = [0.5, -1.2];
/// The step of the test vectors' RK4 step.
const DT: f64 = 0.002;

fn close(got: f64, want: f64, what: &str) {
    assert!(
        (got - want).abs() <= TOL * want.abs().max(1.0),
        "{what}: got {got:.17}, want {want:.17} (diff {:e})",
        got - want
    );
}

fn close_all(got: &[f64], want: &[f64], what: &str) {
    assert_eq!(got.len(), want.len());
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        close(*g, *w, &format!("{what}[{i}]"));
    }
}

#[test]
fn model_1_1_mass_matrix_dynamics_and_rk4_step() {
    let p = PendulumParams::<f64>::model_1_1().to_array();
    let m = two_input::mass_matrix(&X, &p);
    close_all(
        &m[0],
        &[0.15671537609349975, 0.07533765784668073],
        "M row 1",
    );
    close_all(
        &m[1],
        &[0.07533765784668073, 0.05086984812807257],
        "M row 2",
    );
    let f = two_input::dynamics(&X, &U, &p);
    close_all(
        &f,
        &[1.1, -2.0, 28.54091952539921, -53.356095747834516],
        "xdot",
    );
    let want = [
        0.30225689667884814,
        -0.7041063363562711,
        1.1568030195247414,
        -2.1061462414148995,
    ];
    close_all(&two_input::rk4(&X, &U, &p, DT), &want, "rk4");
    close_all(
        &two_input::rk4_sensitivity(&X, &U, &p, DT).x_next,
        &want,
        "rk4_sensitivity.x_next",
    );
}

#[test]
fn model_1_0_dynamics_and_rk4_step() {
    let p = PendulumParams::<f64>::model_1_0().to_array();
    let f = two_input::dynamics(&X, &U, &p);
    close_all(
        &f,
        &[1.1, -2.0, 13.69754035489492, -26.365572796947593],
        "xdot",
    );
    let want = [
        0.30222728124182935,
        -0.7040525054687125,
        1.1272240414214734,
        -2.052392071065101,
    ];
    close_all(&two_input::rk4(&X, &U, &p, DT), &want, "rk4");
    close_all(
        &two_input::rk4_sensitivity(&X, &U, &p, DT).x_next,
        &want,
        "rk4_sensitivity.x_next",
    );
}

#[test]
fn single_input_variants_match_two_input_with_the_other_torque_zero() {
    for p in [
        PendulumParams::<f64>::model_1_1(),
        PendulumParams::model_1_0(),
    ] {
        let p = p.to_array();
        let a = acrobot::dynamics(&X, &[U[1]], &p);
        close_all(
            &a,
            &two_input::dynamics(&X, &[0.0, U[1]], &p),
            "acrobot xdot",
        );
        let b = pendubot::dynamics(&X, &[U[0]], &p);
        close_all(
            &b,
            &two_input::dynamics(&X, &[U[0], 0.0], &p),
            "pendubot xdot",
        );
        close_all(
            &acrobot::rk4(&X, &[U[1]], &p, DT),
            &two_input::rk4(&X, &[0.0, U[1]], &p, DT),
            "acrobot rk4",
        );
        close_all(
            &pendubot::rk4(&X, &[U[0]], &p, DT),
            &two_input::rk4(&X, &[U[0], 0.0], &p, DT),
            "pendubot rk4",
        );
    }
}

/// A value printed with a fixed number of decimals: the tolerance is half a unit of the last digit.
fn printed(s: &str) -> (f64, f64) {
    let decimals = s.split('.').nth(1).map_or(0, str::len);
    (s.parse().unwrap(), 0.5 * 10f64.powi(-(decimals as i32)))
}

fn close_printed(got: f64, want: &str, what: &str) {
    let (w, tol) = printed(want);
    assert!(
        (got - w).abs() <= tol,
        "{what}: got {got:.12}, want {want} (+- {tol:e})"
    );
}

/// Linearisation at upright, model 1.1, rows 3 and 4 (printed with 8-9 decimals).
const A_ROWS: [[&str; 4]; 2] = [
    ["34.45333863", "-26.820907594", "0", "0"],
    ["-25.273895165", "74.534058517", "0", "0"],
];
const B_ROWS: [[&str; 2]; 2] = [
    ["27.179932885", "-44.272653678"],
    ["-44.272653678", "91.772532172"],
];

#[test]
fn linearisation_at_upright_model_1_1() {
    let p = PendulumParams::<f64>::model_1_1().to_array();
    let up = [core::f64::consts::PI, 0.0, 0.0, 0.0];
    let (a, b) = two_input::dynamics_jacobian(&up, &[0.0, 0.0], &p);
    // Rows 1 and 2: d q / dt = dq.
    assert_eq!(a[0], [0.0, 0.0, 1.0, 0.0]);
    assert_eq!(a[1], [0.0, 0.0, 0.0, 1.0]);
    assert_eq!(b[0], [0.0, 0.0]);
    assert_eq!(b[1], [0.0, 0.0]);
    for r in 0..2 {
        for c in 0..4 {
            close_printed(a[2 + r][c], A_ROWS[r][c], &format!("A[{}][{c}]", 2 + r));
        }
        for c in 0..2 {
            close_printed(b[2 + r][c], B_ROWS[r][c], &format!("B[{}][{c}]", 2 + r));
        }
    }
    // The single-input variants: the same A, and the u2 (acrobot) or u1 (pendubot) column of B.
    let (aa, ba) = acrobot::dynamics_jacobian(&up, &[0.0], &p);
    let (ap, bp) = pendubot::dynamics_jacobian(&up, &[0.0], &p);
    for r in 0..4 {
        close_all(&aa[r], &a[r], "acrobot A");
        close_all(&ap[r], &a[r], "pendubot A");
    }
    for r in 0..2 {
        close_printed(ba[2 + r][0], B_ROWS[r][1], &format!("acrobot B[{}]", 2 + r));
        close_printed(
            bp[2 + r][0],
            B_ROWS[r][0],
            &format!("pendubot B[{}]", 2 + r),
        );
    }
}

#[test]
fn energy_and_end_effector_at_rest_and_upright() {
    for params in [
        PendulumParams::<f64>::model_1_1(),
        PendulumParams::model_1_0(),
    ] {
        let p = params.to_array();
        let up = [core::f64::consts::PI, 0.0, 0.0, 0.0];
        let ee = two_input::end_effector(&up, &p);
        close(ee[0], 0.0, "upright ee x");
        close(ee[1], params.l1 + params.l2, "upright ee height");
        let down = two_input::end_effector(&[0.0; 4], &p);
        close(down[1], -(params.l1 + params.l2), "hanging ee height");
        // Upright potential energy: m1 g r1 + m2 g (l1 + r2); kinetic energy 1/2 dq^T M dq.
        let e_up =
            params.m1 * params.g * params.r1 + params.m2 * params.g * (params.l1 + params.r2);
        close(two_input::energy(&up, &p), e_up, "upright energy");
        let m = two_input::mass_matrix(&X, &p);
        let dq = [X[2], X[3]];
        let kin = 0.5
            * (dq[0] * (m[0][0] * dq[0] + m[0][1] * dq[1])
                + dq[1] * (m[1][0] * dq[0] + m[1][1] * dq[1]));
        let (q1, q12) = (X[0], X[0] + X[1]);
        let pot = -params.m1 * params.g * params.r1 * q1.cos()
            - params.m2 * params.g * (params.l1 * q1.cos() + params.r2 * q12.cos());
        close(two_input::energy(&X, &p), kin + pot, "energy at X");
    }
}

#[test]
fn params_round_trip_and_named_values() {
    let p = PendulumParams::<f64>::model_1_0();
    let a = p.to_array();
    assert_eq!(PendulumParams::from_array(&a), p);
    // `p` order: m1, m2, l1, l2, r1, r2, I1, I2, b1, b2, cf1, cf2, Ir, gr, g.
    assert_eq!(
        a,
        [
            0.5234602302310271,
            0.6255677234174437,
            0.2,
            0.3,
            0.2,
            0.25569305436052964,
            0.031887199591513114,
            0.05086984812807257,
            0.001,
            0.001,
            0.16,
            0.12,
            6.287203962819607e-05,
            6.0,
            9.81
        ]
    );
    let q = PendulumParams::<f64>::model_1_1().to_array();
    assert_eq!(
        &q[8..13],
        &[0.0; 5],
        "model 1.1 has no damping, friction or motor inertia"
    );
    assert_eq!(q[..8], a[..8]);
    assert_eq!(q[13..], a[13..]);
}

#[test]
fn model_dispatches_to_the_free_functions() {
    use mpc_runtime::{CostTerm, OcpModel};
    let p = PendulumParams::<f64>::model_1_0().to_array();
    let m = acrobot::Model::new(p);
    let (x, u, dt) = (X, [U[1]], 0.025);
    assert_eq!(m.continuous(&x, &u), acrobot::dynamics(&x, &u, &p));
    assert_eq!(m.discrete(&x, &u, dt), acrobot::rk4(&x, &u, &p, dt));
    let s = m.discrete_sensitivity(&x, &u, dt);
    let t = acrobot::rk4_sensitivity(&x, &u, &p, dt);
    assert_eq!((s.x_next, s.a, s.b), (t.x_next, t.a, t.b));
    let (xr, w) = ([core::f64::consts::PI, 0.0, 0.0, 0.0], [1.0, 2.0, 3.0, 4.0]);
    type Cost =
        fn(&[f64; 4], &[f64; 4], &[f64; 4], &[f64; 15]) -> mpc_runtime::StateQuadratic<f64, 4>;
    let kinds: [(CostTerm, Cost); 3] = [
        (acrobot::cost_term::LINEAR, acrobot::state_cost_linear),
        (acrobot::cost_term::EMBEDDING, acrobot::state_cost_embedding),
        (acrobot::cost_term::ENERGY, acrobot::state_cost_energy),
    ];
    assert_eq!(acrobot::COST_TERM_NAMES, ["linear", "embedding", "energy"]);
    assert_eq!(m.cost_terms(), 3);
    assert_eq!(acrobot::cost_term::LINEAR, CostTerm::LINEAR);
    let mut values = Vec::new();
    for (kind, f) in kinds {
        let a = m.state_cost(kind, &x, &xr, &w);
        let b = f(&x, &xr, &w, &p);
        assert_eq!(
            (a.value, a.grad, a.hess),
            (b.value, b.grad, b.hess),
            "{kind:?}"
        );
        values.push(a.value);
    }
    assert!(
        values[0] != values[1] && values[1] != values[2],
        "the three kinds differ: {values:?}"
    );
    let pm = pendubot::Model::new(p);
    assert_eq!(
        pm.continuous(&x, &[U[0]]),
        pendubot::dynamics(&x, &[U[0]], &p)
    );
}
