//! A unicycle (a differential-drive robot) parking in the plane: `x = (px, py, heading)`,
//! inputs `u = (speed, turn_rate)`, and a round obstacle as a path constraint
//! `h(x) = (px - ox)^2 + (py - oy)^2 >= radius^2` with the centre `(ox, oy)` a parameter.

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
    ocp.build()
}
