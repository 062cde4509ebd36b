//! `use_lqr_for_terminal_cost`: the terminal weight is the infinite-horizon LQR cost-to-go of
//! the stage cost at the upright target (`mpc_runtime::lqr`), from the prediction model.

use generated::{acrobot, PendulumParams};
use mpc_runtime::lqr::riccati_step;
use mpc_runtime::OcpModel;
use pendulum_controller::{ControllerOptions, NX};

mod common;
use common::{build, N};

#[test]
fn the_terminal_weight_is_the_riccati_fixed_point_at_upright() {
    let model = acrobot::Model::new(PendulumParams::<f64>::model_1_1().to_array());
    let mut o = ControllerOptions::<f64, 1, N>::tuned_acrobot();
    let off = build(o.clone(), model);
    assert_eq!(off.mpc().ocp().p_terminal, [[0.0; NX]; NX]);
    o.use_lqr_for_terminal_cost = true;
    let on = build(o.clone(), model);
    let ocp = on.mpc().ocp();
    let p = ocp.p_terminal;
    // The linearisation at the target over the last interval; the stage cost diag(q), diag(r).
    let s = model.discrete_sensitivity(&o.x_target, &[0.0], ocp.interval[N - 1]);
    let mut q = [[0.0; NX]; NX];
    for i in 0..NX {
        q[i][i] = o.q[i];
    }
    let again = riccati_step(&s.a, &s.b, &q, &[[o.r[0]]], &p).unwrap();
    let size = p.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    for i in 0..NX {
        for j in 0..NX {
            assert!((again[i][j] - p[i][j]).abs() <= 1e-9 * size, "{i} {j}");
        }
    }
    // Positive definite (Sylvester: the leading minors of a 2x2 block and the diagonal).
    assert!((0..NX).all(|i| p[i][i] > 0.0));
    assert!(p[0][0] * p[1][1] - p[0][1] * p[1][0] > 0.0);
    // The diagonal terminal weights stay as well.
    assert_eq!(ocp.q_terminal, o.q_final);
    // f32 builds it too, to its own precision.
    let m32 = acrobot::Model::new(PendulumParams::<f32>::model_1_1().to_array());
    let mut o32 = ControllerOptions::<f32, 1, N>::tuned_acrobot();
    o32.use_lqr_for_terminal_cost = true;
    let p32 = build(o32, m32).mpc().ocp().p_terminal;
    for i in 0..NX {
        for j in 0..NX {
            assert!(
                (f64::from(p32[i][j]) - p[i][j]).abs() <= 1e-3 * size,
                "{i} {j}"
            );
        }
    }
}
