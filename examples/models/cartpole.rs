//! The cart-pole of the README's "Your own model": a cart on a track, a pole on a hinge,
//! `x = (p, theta, v, omega)` with `theta = 0` upright, a horizontal force `u` on the cart.
//! Cart mass `M`, a point mass `m` at length `l`:
//!
//! ```text
//! p_dd     = (F + m sin(theta) (l omega^2 - g cos(theta))) / (M + m sin(theta)^2)
//! theta_dd = (g sin(theta) - cos(theta) p_dd) / l
//! ```

use mpc_codegen::{Ocp, OcpModule};

/// RK4 substeps per shooting interval.
const RK4_SUBSTEPS: usize = 2;

/// The cart-pole module `cartpole`.
pub fn cartpole() -> OcpModule {
    let ocp = Ocp::new("cartpole");
    let [_p, theta, v, omega] = ocp.states(["p", "theta", "v", "omega"]);
    let [force] = ocp.inputs(["force"]);
    let [m_cart, m_pole, l, g] = ocp.params(["m_cart", "m_pole", "l", "g"]);
    let (s, c) = (theta.sin(), theta.cos());
    let acc = (force + m_pole * s * (l * omega * omega - g * c)) / (m_cart + m_pole * s * s);
    let alpha = (g * s - c * acc) / l;
    ocp.dynamics([v, omega, acc, alpha]);
    // The pole tip's height above the hinge, for plots.
    ocp.output(
        "tip_height",
        "The pole tip's height above the hinge.",
        l * c,
    );
    ocp.build().rk4_substeps(RK4_SUBSTEPS)
}
