//! The double-pendulum plant of RealAIGym (`docs/model.md` §1-§6), written independently of the
//! generated code.
//!
//! State `x = (q1, q2, dq1, dq2)`, angles from the free-hanging position, `q2` relative to link 1.
//! The plant accepts a torque on both joints; which joint a controller may drive is a property of the
//! [`Robot`], not of the plant.

use serde::{Deserialize, Serialize};

/// Gravitational acceleration used by both RealAIGym models (m/s^2).
pub const GRAVITY: f64 = 9.81;
/// Slope of the smooth Coulomb friction `cf atan(slope dq)`.
pub const COULOMB_SLOPE: f64 = 100.0;
/// Torque limit on the active joint in the competition and the robustness benchmark (N m).
pub const TORQUE_LIMIT: f64 = 6.0;
/// Integration step of the RealAIGym simulator (s).
pub const DT: f64 = 0.002;

/// The two robots of the AI Olympics: which joint carries the motor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Robot {
    /// Only the elbow (joint 2) is actuated.
    Acrobot,
    /// Only the shoulder (joint 1) is actuated.
    Pendubot,
}

impl Robot {
    /// Both robots, in the order the tool reports them.
    pub const ALL: [Robot; 2] = [Robot::Acrobot, Robot::Pendubot];

    /// Index (0 or 1) of the actuated joint.
    pub fn active_joint(self) -> usize {
        match self {
            Robot::Acrobot => 1,
            Robot::Pendubot => 0,
        }
    }

    /// Index (0 or 1) of the passive joint.
    pub fn passive_joint(self) -> usize {
        1 - self.active_joint()
    }

    /// Lower-case name as used on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            Robot::Acrobot => "acrobot",
            Robot::Pendubot => "pendubot",
        }
    }

    /// Per-joint torque limit with `limit` on the active joint and 0 on the passive one.
    pub fn active_only_limit(self, limit: f64) -> [f64; 2] {
        let mut l = [0.0; 2];
        l[self.active_joint()] = limit;
        l
    }
}

impl std::fmt::Display for Robot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Physical parameters of the double pendulum (`docs/model.md` §6, the parameter table).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// Link masses (kg).
    pub m: [f64; 2],
    /// Link lengths (m).
    pub l: [f64; 2],
    /// Distances from the joints to the links' centres of mass (m).
    pub r: [f64; 2],
    /// Link inertias about their joints (kg m^2).
    pub inertia: [f64; 2],
    /// Viscous damping (N m s).
    pub b: [f64; 2],
    /// Coulomb friction (N m).
    pub cf: [f64; 2],
    /// Motor rotor inertia (kg m^2).
    pub ir: f64,
    /// Gear ratio.
    pub gr: f64,
    /// Gravitational acceleration (m/s^2).
    pub g: f64,
}

/// Masses of model 1.0/1.1 (kg).
pub const MASSES: [f64; 2] = [0.5234602302310271, 0.6255677234174437];
/// Link lengths (m).
pub const LENGTHS: [f64; 2] = [0.2, 0.3];
/// Centre-of-mass distances (m).
pub const COM: [f64; 2] = [0.2, 0.25569305436052964];
/// Link inertias (kg m^2).
pub const INERTIAS: [f64; 2] = [0.031887199591513114, 0.05086984812807257];
/// Gear ratio of both motors.
pub const GEAR_RATIO: f64 = 6.0;
/// Viscous damping of model 1.0 (N m s).
pub const DAMPING_1_0: [f64; 2] = [0.001, 0.001];
/// Coulomb friction of model 1.0 (N m).
pub const COULOMB_1_0: [f64; 2] = [0.16, 0.12];
/// Motor inertia of model 1.0 (kg m^2).
pub const ROTOR_INERTIA_1_0: f64 = 6.287203962819607e-05;

/// Model 1.1: the competition simulation (no friction, no motor inertia).
pub const MODEL_1_1: Params = Params {
    m: MASSES,
    l: LENGTHS,
    r: COM,
    inertia: INERTIAS,
    b: [0.0, 0.0],
    cf: [0.0, 0.0],
    ir: 0.0,
    gr: GEAR_RATIO,
    g: GRAVITY,
};

/// Model 1.0: the identified hardware (friction, damping and motor inertia on).
pub const MODEL_1_0: Params = Params {
    m: MASSES,
    l: LENGTHS,
    r: COM,
    inertia: INERTIAS,
    b: DAMPING_1_0,
    cf: COULOMB_1_0,
    ir: ROTOR_INERTIA_1_0,
    gr: GEAR_RATIO,
    g: GRAVITY,
};

/// A 2 x 2 matrix, row major.
pub type Mat2 = [[f64; 2]; 2];
/// A state `(q1, q2, dq1, dq2)`.
pub type State = [f64; 4];

impl Params {
    /// Model 1.0 with `Ir = b = cf = 0`: the nominal plant of the robustness benchmark
    /// (`docs/protocols.md` §4).
    pub fn robustness_nominal() -> Params {
        Params {
            b: [0.0; 2],
            cf: [0.0; 2],
            ir: 0.0,
            ..MODEL_1_0
        }
    }

    /// Upright end-effector height `l1 + l2` (m).
    pub fn upright_height(&self) -> f64 {
        self.l[0] + self.l[1]
    }

    /// Mass matrix `M(q)`.
    pub fn mass_matrix(&self, q2: f64) -> Mat2 {
        let [_, m2] = self.m;
        let l1 = self.l[0];
        let r2 = self.r[1];
        let [i1, i2] = self.inertia;
        let c2 = q2.cos();
        let gr = self.gr;
        let ir = self.ir;
        let m11 = i1 + i2 + m2 * l1 * l1 + 2.0 * m2 * l1 * r2 * c2 + gr * gr * ir + ir;
        let m12 = i2 + m2 * l1 * r2 * c2 - gr * ir;
        let m22 = i2 + gr * gr * ir;
        [[m11, m12], [m12, m22]]
    }

    /// Coriolis matrix `C(q, dq)` (so that the term in the dynamics is `C dq`).
    pub fn coriolis(&self, x: &State) -> Mat2 {
        let k = self.m[1] * self.l[0] * self.r[1] * x[1].sin();
        [[-2.0 * k * x[3], -k * x[3]], [k * x[2], 0.0]]
    }

    /// Gravity torque vector `G(q)` (it enters the dynamics with a plus sign).
    pub fn gravity(&self, q1: f64, q2: f64) -> [f64; 2] {
        let [m1, m2] = self.m;
        let [r1, r2] = self.r;
        let l1 = self.l[0];
        let g = self.g;
        let s12 = (q1 + q2).sin();
        [
            -m1 * g * r1 * q1.sin() - m2 * g * (l1 * q1.sin() + r2 * s12),
            -m2 * g * r2 * s12,
        ]
    }

    /// Friction `F_i = b_i dq_i + cf_i atan(100 dq_i)`.
    pub fn friction(&self, dq: [f64; 2]) -> [f64; 2] {
        [0, 1].map(|i| self.b[i] * dq[i] + self.cf[i] * (COULOMB_SLOPE * dq[i]).atan())
    }

    /// Joint accelerations `M^-1 (tau - C dq + G - F)` for a torque on both joints.
    pub fn acceleration(&self, x: &State, tau: [f64; 2]) -> [f64; 2] {
        let m = self.mass_matrix(x[1]);
        let c = self.coriolis(x);
        let g = self.gravity(x[0], x[1]);
        let f = self.friction([x[2], x[3]]);
        let rhs = [0, 1].map(|i| tau[i] - (c[i][0] * x[2] + c[i][1] * x[3]) + g[i] - f[i]);
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        [
            (m[1][1] * rhs[0] - m[0][1] * rhs[1]) / det,
            (-m[1][0] * rhs[0] + m[0][0] * rhs[1]) / det,
        ]
    }

    /// Time derivative of the state.
    pub fn xdot(&self, x: &State, tau: [f64; 2]) -> State {
        let a = self.acceleration(x, tau);
        [x[2], x[3], a[0], a[1]]
    }

    /// One classical RK4 step of length `dt` with the torque held.
    pub fn rk4_step(&self, x: &State, tau: [f64; 2], dt: f64) -> State {
        let add = |a: &State, k: &State, h: f64| [0, 1, 2, 3].map(|i| a[i] + h * k[i]);
        let k1 = self.xdot(x, tau);
        let k2 = self.xdot(&add(x, &k1, 0.5 * dt), tau);
        let k3 = self.xdot(&add(x, &k2, 0.5 * dt), tau);
        let k4 = self.xdot(&add(x, &k3, dt), tau);
        [0, 1, 2, 3].map(|i| x[i] + dt * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]) / 6.0)
    }

    /// Positions of the elbow and of the end effector `(ee1, ee2)`, each `(x, y)` (m).
    pub fn forward_kinematics(&self, q1: f64, q2: f64) -> ([f64; 2], [f64; 2]) {
        let ee1 = [self.l[0] * q1.sin(), -self.l[0] * q1.cos()];
        let ee2 = [
            ee1[0] + self.l[1] * (q1 + q2).sin(),
            ee1[1] - self.l[1] * (q1 + q2).cos(),
        ];
        (ee1, ee2)
    }

    /// End-effector height `ee2_y` (m).
    pub fn ee_height(&self, x: &State) -> f64 {
        self.forward_kinematics(x[0], x[1]).1[1]
    }

    /// Total energy `1/2 dq^T M dq + E_pot` (J).
    pub fn energy(&self, x: &State) -> f64 {
        let m = self.mass_matrix(x[1]);
        let dq = [x[2], x[3]];
        let kin = 0.5
            * (dq[0] * (m[0][0] * dq[0] + m[0][1] * dq[1])
                + dq[1] * (m[1][0] * dq[0] + m[1][1] * dq[1]));
        let [m1, m2] = self.m;
        let [r1, r2] = self.r;
        let pot = -m1 * self.g * r1 * x[0].cos()
            - m2 * self.g * (self.l[0] * x[0].cos() + r2 * (x[0] + x[1]).cos());
        kin + pot
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const X: State = [0.3, -0.7, 1.1, -2.0];
    const U: [f64; 2] = [0.5, -1.2];
    const TOL: f64 = 1e-12;

    fn assert_close(a: &[f64], b: &[f64], tol: f64) {
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert!((x - y).abs() <= tol, "component {i}: {x} vs {y}");
        }
    }

    #[test]
    fn mass_matrix_matches_reference() {
        let m = MODEL_1_1.mass_matrix(X[1]);
        assert_close(
            &[m[0][0], m[0][1], m[1][0], m[1][1]],
            &[
                0.15671537609349975,
                0.07533765784668073,
                0.07533765784668073,
                0.05086984812807257,
            ],
            TOL,
        );
    }

    #[test]
    fn model_1_1_xdot_and_rk4_match_reference() {
        let xd = MODEL_1_1.xdot(&X, U);
        assert_close(
            &xd,
            &[1.1, -2.0, 28.54091952539921, -53.356095747834516],
            TOL,
        );
        let x1 = MODEL_1_1.rk4_step(&X, U, DT);
        assert_close(
            &x1,
            &[
                0.30225689667884814,
                -0.7041063363562711,
                1.1568030195247414,
                -2.1061462414148995,
            ],
            TOL,
        );
    }

    #[test]
    fn model_1_0_xdot_and_rk4_match_reference() {
        let xd = MODEL_1_0.xdot(&X, U);
        assert_close(
            &xd,
            &[1.1, -2.0, 13.69754035489492, -26.365572796947593],
            TOL,
        );
        let x1 = MODEL_1_0.rk4_step(&X, U, DT);
        assert_close(
            &x1,
            &[
                0.30222728124182935,
                -0.7040525054687125,
                1.1272240414214734,
                -2.052392071065101,
            ],
            TOL,
        );
    }

    #[test]
    fn linearisation_at_upright_matches_reference() {
        // Central differences of the exact model; the reference rows are given to 1e-9.
        let up: State = [std::f64::consts::PI, 0.0, 0.0, 0.0];
        let h = 1e-6;
        let mut a = [[0.0; 2]; 2];
        for j in 0..2 {
            let mut p = up;
            let mut m = up;
            p[j] += h;
            m[j] -= h;
            let (fp, fm) = (MODEL_1_1.xdot(&p, [0.0; 2]), MODEL_1_1.xdot(&m, [0.0; 2]));
            for i in 0..2 {
                a[i][j] = (fp[2 + i] - fm[2 + i]) / (2.0 * h);
            }
        }
        assert_close(&a[0], &[34.45333863, -26.820907594], 1e-6);
        assert_close(&a[1], &[-25.273895165, 74.534058517], 1e-6);
        let b1 = MODEL_1_1.xdot(&up, [1.0, 0.0]);
        let b2 = MODEL_1_1.xdot(&up, [0.0, 1.0]);
        assert_close(&[b1[2], b2[2]], &[27.179932885, -44.272653678], 1e-8);
        assert_close(&[b1[3], b2[3]], &[-44.272653678, 91.772532172], 1e-8);
    }

    #[test]
    fn kinematics_and_energy_at_rest_positions() {
        let p = MODEL_1_1;
        assert!((p.ee_height(&[0.0; 4]) + 0.5).abs() < TOL);
        assert!((p.ee_height(&[std::f64::consts::PI, 0.0, 0.0, 0.0]) - 0.5).abs() < TOL);
        // Gravity torque vanishes at both equilibria; energy is potential only.
        let g = p.gravity(0.0, 0.0);
        assert_close(&g, &[0.0, 0.0], TOL);
        let e_down = p.energy(&[0.0; 4]);
        let expected = -p.m[0] * p.g * p.r[0] - p.m[1] * p.g * (p.l[0] + p.r[1]);
        assert!((e_down - expected).abs() < TOL);
    }

    #[test]
    fn robot_joints() {
        assert_eq!(Robot::Acrobot.active_joint(), 1);
        assert_eq!(Robot::Pendubot.active_joint(), 0);
        assert_eq!(Robot::Acrobot.active_only_limit(6.0), [0.0, 6.0]);
        assert_eq!(Robot::Pendubot.active_only_limit(6.0), [6.0, 0.0]);
    }
}
