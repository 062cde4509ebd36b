//! A unicycle (a differential-drive robot) parking in the plane: `x = (px, py, heading)`,
//! inputs `u = (speed, turn_rate)`, and a round obstacle as a path constraint
//! `h(x) = (px - ox)^2 + (py - oy)^2 >= radius^2` with the centre `(ox, oy)` a parameter, and
//! its stage cost as one Gauss-Newton term in `(x, u)`.

use mpc_codegen::{Ocp, OcpModule};

/// The unicycle module `unicycle`.
pub fn unicycle() -> OcpModule {
    let ocp = Ocp::new("unicycle");
    let [px, py, heading] = ocp.states(["px", "py", "heading"]);
    let [speed, turn_rate] = ocp.inputs(["speed", "turn_rate"]);
    let [ox, oy] = ocp.params(["ox", "oy"]);
    ocp.dynamics([speed * heading.cos(), speed * heading.sin(), turn_rate]);
    let (dx, dy) = (px - ox, py - oy);
    ocp.constraint(
        "obstacle",
        "The squared distance `(px - ox)^2 + (py - oy)^2` from the obstacle's centre.",
        [dx * dx + dy * dy],
    );
    // The linear state term plus the solvers' input term `1/2 r u^2` as one stage term in
    // `(x, u)`, with the input weights the model's parameters (`cost_term::TRACKING_COST`).
    let (x_ref, w) = (ocp.reference(), ocp.weights());
    let [r_speed, r_turn] = ocp.params(["r_speed", "r_turn"]);
    ocp.stage_cost(
        "tracking_cost",
        "Gauss-Newton model of `1/2 (sum_i w_i (x_i - x_ref_i)^2 + r_speed speed^2 + r_turn turn_rate^2)`.",
        &[
            (px - x_ref[0], w[0]),
            (py - x_ref[1], w[1]),
            (heading - x_ref[2], w[2]),
            (speed, r_speed),
            (turn_rate, r_turn),
        ],
    );
    ocp.build()
}
