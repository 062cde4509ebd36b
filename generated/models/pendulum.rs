//! The RealAIGym double pendulum (acrobot, pendubot, two-input), defined through the public
//! `mpc_codegen::Ocp` API (`docs/model.md` §2-§3). Used by `build.rs` and by the tests (which
//! vary its options).
//!
//! State `x = (q1, q2, dq1, dq2)`, parameters `p` in the order of [`PARAM_NAMES`]:
//!
//! ```text
//! qdd = M(q)^-1 (B u - C(q, dq) dq + G(q) - F(dq))
//! M11 = I1 + I2 + m2 l1^2 + 2 m2 l1 r2 cos q2 + gr^2 Ir + Ir
//! M12 = M21 = I2 + m2 l1 r2 cos q2 - gr Ir,   M22 = I2 + gr^2 Ir
//! C dq = (-2 m2 l1 r2 sin q2 dq1 dq2 - m2 l1 r2 sin q2 dq2^2,  m2 l1 r2 sin q2 dq1^2)
//! G = (-m1 g r1 sin q1 - m2 g (l1 sin q1 + r2 sin(q1 + q2)),  -m2 g r2 sin(q1 + q2))
//! F_i = b_i dq_i + cf_i atan(k dq_i),   k = FRICTION_SLOPE
//! ```
//!
//! `M^-1` is the closed-form 2x2 inverse `[[M22, -M12], [-M12, M11]] / det M`. The sine/cosine
//! embedding and the energy cost are the model's own residuals; the generator pairs every sine
//! and cosine of one angle into one `sin_cos` call.
//!
//! Differentiation mode: the RK4 sensitivities have 4 outputs and 4 + NU inputs, so reverse mode
//! (4 adjoint sweeps) beats forward mode (4 + NU tangent sweeps); `DiffMode::Auto` builds both
//! and keeps the smaller (the test `diff_mode_op_counts` checks that reverse mode wins).
//! Chaining the dynamics' Jacobian through the stages (`SensitivityForm::ChainedStages`, what
//! `build.rs` gives the simulation modules) takes about a quarter fewer operations still
//! (`chained_stage_sensitivities_are_smaller`).

use mpc_codegen::{Ex, Ocp, OcpModule};

/// Slope `k` of the smooth Coulomb friction `cf atan(k dq)` (`docs/model.md` §3).
pub const FRICTION_SLOPE: f64 = 100.0;

/// The parameter names in `p` order (`docs/model.md` §6).
pub const PARAM_NAMES: [&str; 15] = [
    "m1", "m2", "l1", "l2", "r1", "r2", "i1", "i2", "b1", "b2", "cf1", "cf2", "ir", "gr", "g",
];

/// The parameters that are zero in model 1.1, the competition simulation's plant
/// (`docs/model.md` §6): viscous and Coulomb friction and the motor inertia.
pub const MODEL_1_1_ZEROS: [&str; 5] = ["b1", "b2", "cf1", "cf2", "ir"];

/// `module` with the parameters model 1.1 has zero folded at build time (the `*_sim` modules):
/// their friction terms (an `atan` each) and motor-inertia terms vanish.
pub fn model_1_1_folded(module: OcpModule) -> OcpModule {
    MODEL_1_1_ZEROS
        .iter()
        .fold(module, |m, name| m.fold_param(name, 0.0))
}

/// The parameters that are zero in model 1.1 and that the online identification does not
/// estimate (`pendulum/src/identification.rs` estimates the inertial ones, the motor inertia and
/// the viscous damping): the Coulomb friction coefficients.
pub const MODEL_1_1_UNIDENTIFIED_ZEROS: [&str; 2] = ["cf1", "cf2"];

/// `module` with the Coulomb friction coefficients, zero in model 1.1, folded at build time (the
/// `*_sim_identified` modules): their friction terms (an `atan` each) vanish, the parameters the
/// online identification changes stay runtime values.
pub fn model_1_1_unidentified_folded(module: OcpModule) -> OcpModule {
    MODEL_1_1_UNIDENTIFIED_ZEROS
        .iter()
        .fold(module, |m, name| m.fold_param(name, 0.0))
}

/// Which joints are driven.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Actuation {
    /// Only the elbow: `B u = (0, u)`.
    Acrobot,
    /// Only the shoulder: `B u = (u, 0)`.
    Pendubot,
    /// Both joints: `B = I` (friction compensation on the passive joint, test vectors).
    TwoInput,
}

/// How the sine and cosine of the absolute angle `q1 + q2` of link 2 are computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum AngleSum {
    /// By the angle-addition identities from `sin_cos(q1)` and `sin_cos(q2)`: 2 `sin_cos` calls per
    /// dynamics evaluation instead of 3, for 6 multiply-adds (differs from `Direct` by rounding).
    #[default]
    Expand,
    /// By `sin_cos(q1 + q2)`.
    Direct,
}

/// The double pendulum's options.
#[derive(Clone, Copy, Debug)]
pub struct Pendulum {
    /// The actuation.
    pub actuation: Actuation,
    /// Slope of the smooth Coulomb friction.
    pub friction_slope: f64,
    /// How `sin(q1 + q2)` and `cos(q1 + q2)` are computed.
    pub angle_sum: AngleSum,
}

/// The index of each parameter in `p` (the order of [`PARAM_NAMES`]).
mod param {
    pub const M1: usize = 0;
    pub const M2: usize = 1;
    pub const L1: usize = 2;
    pub const L2: usize = 3;
    pub const R1: usize = 4;
    pub const R2: usize = 5;
    pub const I1: usize = 6;
    pub const I2: usize = 7;
    pub const B1: usize = 8;
    pub const B2: usize = 9;
    pub const CF1: usize = 10;
    pub const CF2: usize = 11;
    pub const IR: usize = 12;
    pub const GR: usize = 13;
    pub const G: usize = 14;
}
use param::*;

/// The parameter symbols, indexed by [`param`].
type Params<'a> = [Ex<'a>; 15];

impl Pendulum {
    /// The given actuation with the default friction slope and angle addition.
    pub fn new(actuation: Actuation) -> Self {
        Pendulum {
            actuation,
            friction_slope: FRICTION_SLOPE,
            angle_sum: AngleSum::default(),
        }
    }

    /// `(sin(q1 + q2), cos(q1 + q2))`.
    fn sin_cos_sum<'a>(&self, q1: Ex<'a>, q2: Ex<'a>) -> (Ex<'a>, Ex<'a>) {
        match self.angle_sum {
            AngleSum::Direct => {
                let q12 = q1 + q2;
                (q12.sin(), q12.cos())
            }
            AngleSum::Expand => {
                let (s1, c1, s2, c2) = (q1.sin(), q1.cos(), q2.sin(), q2.cos());
                let (a, b, c, d) = (s1 * c2, c1 * s2, c1 * c2, s1 * s2);
                (a + b, c - d)
            }
        }
    }

    /// The mass matrix `M(q)`.
    fn mass_matrix<'a>(x: &[Ex<'a>; 4], p: &Params<'a>) -> [[Ex<'a>; 2]; 2] {
        let c2 = x[1].cos();
        let coup = p[M2] * (p[L1] * p[R2]) * c2;
        let gr2ir = p[GR].powi(2) * p[IR];
        let m2l1sq = p[M2] * p[L1].powi(2);
        let coup2 = 2.0 * coup;
        let m11 = p[I1] + p[I2] + m2l1sq + coup2 + gr2ir + p[IR];
        let grir = p[GR] * p[IR];
        let m12 = p[I2] + coup - grir;
        let m22 = p[I2] + gr2ir;
        [[m11, m12], [m12, m22]]
    }

    /// The continuous dynamics `x_dot = f(x, u, p)`.
    fn dynamics<'a>(
        &self,
        ocp: &'a Ocp,
        x: &[Ex<'a>; 4],
        bu: [Ex<'a>; 2],
        p: &Params<'a>,
    ) -> [Ex<'a>; 4] {
        let [q1, q2, dq1, dq2] = *x;
        let [[m11, m12], [_, m22]] = Self::mass_matrix(x, p);
        let (s1, s2) = (q1.sin(), q2.sin());
        let (s12, _) = self.sin_cos_sum(q1, q2);
        // Coriolis and centrifugal terms C(q, dq) dq.
        let h = p[M2] * (p[L1] * p[R2]) * s2;
        let cdq1 = -(h * (2.0 * (dq1 * dq2) + dq2.powi(2)));
        let cdq2 = h * dq1.powi(2);
        // Gravity G(q).
        let g1a = p[M1] * p[R1] * p[G] * s1;
        let l1s1 = p[L1] * s1;
        let r2s12 = p[R2] * s12;
        let arm = l1s1 + r2s12;
        let m2g = p[M2] * p[G];
        let g1 = -(g1a + m2g * arm);
        let g2 = -(m2g * r2s12);
        // Viscous and smooth Coulomb friction F(dq).
        let k = ocp.constant(self.friction_slope);
        let fric = |b: Ex<'a>, cf: Ex<'a>, dq: Ex<'a>| b * dq + cf * (k * dq).atan();
        let f1 = fric(p[B1], p[CF1], dq1);
        let f2 = fric(p[B2], p[CF2], dq2);
        let rhs1 = bu[0] - cdq1 + g1 - f1;
        let rhs2 = bu[1] - cdq2 + g2 - f2;
        // Closed-form inverse of the symmetric 2x2 mass matrix.
        let inv_det = 1.0 / (m11 * m22 - m12.powi(2));
        let qdd1 = (m22 * rhs1 - m12 * rhs2) * inv_det;
        let qdd2 = (m11 * rhs2 - m12 * rhs1) * inv_det;
        [dq1, dq2, qdd1, qdd2]
    }

    /// Total energy `1/2 dq^T M dq + E_pot`.
    fn energy<'a>(&self, x: &[Ex<'a>; 4], p: &Params<'a>) -> Ex<'a> {
        let [[m11, m12], [_, m22]] = Self::mass_matrix(x, p);
        let (dq1, dq2) = (x[2], x[3]);
        let (dq1sq, dq2sq, dq12) = (dq1.powi(2), dq2.powi(2), dq1 * dq2);
        let (a, b, c) = (m11 * dq1sq, 2.0 * (m12 * dq12), m22 * dq2sq);
        let kin = 0.5 * (a + b + c);
        let c1 = x[0].cos();
        let (_, c12) = self.sin_cos_sum(x[0], x[1]);
        let p1 = p[M1] * p[R1] * p[G] * c1;
        let arm = p[L1] * c1 + p[R2] * c12;
        let pot = p1 + p[M2] * p[G] * arm;
        kin - pot
    }

    /// The end-effector (tip of link 2) position `(x, y)`; `y` is its height.
    fn end_effector<'a>(&self, x: &[Ex<'a>; 4], p: &Params<'a>) -> [Ex<'a>; 2] {
        let (s1, c1) = (x[0].sin(), x[0].cos());
        let (s12, c12) = self.sin_cos_sum(x[0], x[1]);
        let ex = p[L1] * s1 + p[L2] * s12;
        let s = p[L1] * c1 + p[L2] * c12;
        [ex, -s]
    }

    /// The module `name` of this pendulum: dynamics, mass matrix, energy, end effector and the
    /// linear, embedding and energy cost terms.
    pub fn module(&self, name: &str) -> OcpModule {
        let ocp = Ocp::new(name);
        let x = ocp.states(["q1", "q2", "dq1", "dq2"]);
        let zero = ocp.constant(0.0);
        let bu = match self.actuation {
            Actuation::Acrobot => {
                let [tau2] = ocp.inputs(["tau2"]);
                [zero, tau2]
            }
            Actuation::Pendubot => {
                let [tau1] = ocp.inputs(["tau1"]);
                [tau1, zero]
            }
            Actuation::TwoInput => ocp.inputs(["tau1", "tau2"]),
        };
        let p: Params = ocp.params(PARAM_NAMES);
        ocp.dynamics(self.dynamics(&ocp, &x, bu, &p));
        ocp.output(
            "mass_matrix",
            "The mass matrix `M(q)` (symmetric).",
            Self::mass_matrix(&x, &p),
        );
        ocp.output(
            "energy",
            "The total energy `1/2 dq^T M dq + E_pot`.",
            self.energy(&x, &p),
        );
        ocp.output(
            "end_effector",
            "The end-effector position `(x, y)`; `y` is its height above the shoulder.",
            self.end_effector(&x, &p),
        );
        let x_ref: [Ex; 4] = ocp.reference().try_into().expect("four states");
        let w = ocp.weights();
        let mut embedding = Vec::new();
        for i in 0..2 {
            let (sa, ca) = (x[i].sin(), x[i].cos());
            let (sb, cb) = (x_ref[i].sin(), x_ref[i].cos());
            embedding.push((sa - sb, w[i]));
            embedding.push((ca - cb, w[i]));
        }
        embedding.push((x[2] - x_ref[2], w[2]));
        embedding.push((x[3] - x_ref[3], w[3]));
        ocp.state_cost(
            "embedding",
            "Gauss-Newton model of `1/2 r^T W r` on the angle embedding\n\
             `r = (sin q1 - sin q1r, cos q1 - cos q1r, sin q2 - sin q2r, cos q2 - cos q2r,\n\
             dq1 - dq1r, dq2 - dq2r)`, `W = diag(w0, w0, w1, w1, w2, w3)`.",
            &embedding,
        );
        let energy_error = self.energy(&x, &p) - self.energy(&x_ref, &p);
        ocp.state_cost(
            "energy",
            "Gauss-Newton model of `1/2 w0 (E(x) - E(x_ref))^2` (total energy `E`).",
            &[(energy_error, w[0])],
        );
        ocp.build()
    }
}
