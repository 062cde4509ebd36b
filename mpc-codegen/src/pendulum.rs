//! The RealAIGym double pendulum (acrobot, pendubot, two-input) and its emitted module.
//!
//! State `x = (q1, q2, dq1, dq2)`, parameters `p` in the order of [`Param`]:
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
//! `M^-1` is the closed-form 2x2 inverse `[[M22, -M12], [-M12, M11]] / det M`.
//!
//! Differentiation mode: the RK4 sensitivities `d x_next / d (x, u)` have 4 outputs and 4 + NU
//! inputs. Forward mode needs 4 + NU tangent sweeps, reverse mode 4 adjoint sweeps; both reuse the
//! hash-consed local partials of each node. Measured total op counts of the emitted
//! `rk4_sensitivity` (1 substep, default options, all ops and calls):
//!
//! | variant   | forward | reverse |
//! |-----------|---------|---------|
//! | acrobot   | 1475    | 1370    |
//! | pendubot  | 1481    | 1359    |
//! | two_input | 1677    | 1384    |
//!
//! so reverse mode is used; [`DiffMode::Auto`] (the default) builds both and keeps the smaller,
//! and the test `diff_mode_op_counts` checks that reverse mode wins for every variant.

use proc_macro2::{Literal, TokenStream};
use quote::quote;

use crate::cost::gauss_newton;
use crate::diff::{jacobian, DiffMode};
use crate::emit::{
    emit_function, render, Arg, CodegenError, EmittedModule, Function, FunctionReport, Output,
};
use crate::expr::{Graph, Id, SymbolKind};
use crate::integrator::rk4;

/// Number of states `(q1, q2, dq1, dq2)`.
pub const NX: usize = 4;
/// Number of model parameters.
pub const NP: usize = 15;
/// Slope `k` of the smooth Coulomb friction `cf atan(k dq)` (`docs/model.md` §3).
pub const FRICTION_SLOPE: f64 = 100.0;
/// Default number of RK4 substeps per shooting interval.
pub const DEFAULT_RK4_SUBSTEPS: usize = 1;

/// The model parameters, in the order of the parameter vector `p`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(usize)]
pub enum Param {
    /// Mass of link 1 (kg).
    M1,
    /// Mass of link 2 (kg).
    M2,
    /// Length of link 1 (m).
    L1,
    /// Length of link 2 (m).
    L2,
    /// Centre-of-mass distance of link 1 (m).
    R1,
    /// Centre-of-mass distance of link 2 (m).
    R2,
    /// Inertia of link 1 about its joint (kg m^2).
    I1,
    /// Inertia of link 2 about its joint (kg m^2).
    I2,
    /// Viscous damping of joint 1 (N m s).
    B1,
    /// Viscous damping of joint 2 (N m s).
    B2,
    /// Coulomb friction of joint 1 (N m).
    Cf1,
    /// Coulomb friction of joint 2 (N m).
    Cf2,
    /// Motor rotor inertia (kg m^2).
    Ir,
    /// Gear ratio.
    Gr,
    /// Gravity (m/s^2).
    G,
}

/// The parameter names in `p` order.
pub const PARAM_NAMES: [&str; NP] = [
    "m1", "m2", "l1", "l2", "r1", "r2", "i1", "i2", "b1", "b2", "cf1", "cf2", "ir", "gr", "g",
];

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

impl Actuation {
    /// The number of inputs.
    pub fn nu(self) -> usize {
        match self {
            Actuation::Acrobot | Actuation::Pendubot => 1,
            Actuation::TwoInput => 2,
        }
    }
}

/// The symbolic double pendulum over one graph.
#[derive(Clone, Copy, Debug)]
pub struct DoublePendulum {
    /// The actuation.
    pub actuation: Actuation,
    /// Slope of the smooth Coulomb friction.
    pub friction_slope: f64,
    /// How `sin(q1 + q2)` and `cos(q1 + q2)` are computed.
    pub angle_sum: AngleSum,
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

impl DoublePendulum {
    fn par(p: &[Id], k: Param) -> Id {
        p[k as usize]
    }

    /// `(sin(q1 + q2), cos(q1 + q2))`.
    fn sin_cos_sum(&self, g: &mut Graph, q1: Id, q2: Id) -> (Id, Id) {
        match self.angle_sum {
            AngleSum::Direct => {
                let q12 = g.add(q1, q2);
                (g.sin(q12), g.cos(q12))
            }
            AngleSum::Expand => {
                let (s1, c1, s2, c2) = (g.sin(q1), g.cos(q1), g.sin(q2), g.cos(q2));
                let a = g.mul(s1, c2);
                let b = g.mul(c1, s2);
                let c = g.mul(c1, c2);
                let d = g.mul(s1, s2);
                (g.add(a, b), g.sub(c, d))
            }
        }
    }

    /// The mass matrix `M(q)`.
    pub fn mass_matrix(&self, g: &mut Graph, x: &[Id], p: &[Id]) -> [[Id; 2]; 2] {
        let [m2, l1, r2, i1, i2, ir, gr] = [
            Param::M2,
            Param::L1,
            Param::R2,
            Param::I1,
            Param::I2,
            Param::Ir,
            Param::Gr,
        ]
        .map(|k| Self::par(p, k));
        let c2 = g.cos(x[1]);
        let l1r2 = g.mul(l1, r2);
        let m2l1r2 = g.mul(m2, l1r2);
        let coup = g.mul(m2l1r2, c2);
        let gr2 = g.powi(gr, 2);
        let gr2ir = g.mul(gr2, ir);
        let l1sq = g.powi(l1, 2);
        let m2l1sq = g.mul(m2, l1sq);
        let two = g.constant(2.0);
        let coup2 = g.mul(two, coup);
        let m11 = g.sum(&[i1, i2, m2l1sq, coup2, gr2ir, ir]);
        let grir = g.mul(gr, ir);
        let m12a = g.add(i2, coup);
        let m12 = g.sub(m12a, grir);
        let m22 = g.add(i2, gr2ir);
        [[m11, m12], [m12, m22]]
    }

    /// `B u` for this actuation.
    fn bu(&self, g: &mut Graph, u: &[Id]) -> [Id; 2] {
        let zero = g.constant(0.0);
        match self.actuation {
            Actuation::Acrobot => [zero, u[0]],
            Actuation::Pendubot => [u[0], zero],
            Actuation::TwoInput => [u[0], u[1]],
        }
    }

    /// The continuous dynamics `x_dot = f(x, u, p)`.
    pub fn dynamics(&self, g: &mut Graph, x: &[Id], u: &[Id], p: &[Id]) -> Vec<Id> {
        let [m1, m2, l1, r1, r2, b1, b2, cf1, cf2, grav] = [
            Param::M1,
            Param::M2,
            Param::L1,
            Param::R1,
            Param::R2,
            Param::B1,
            Param::B2,
            Param::Cf1,
            Param::Cf2,
            Param::G,
        ]
        .map(|k| Self::par(p, k));
        let (q1, q2, dq1, dq2) = (x[0], x[1], x[2], x[3]);
        let [[m11, m12], [_, m22]] = self.mass_matrix(g, x, p);
        let s1 = g.sin(q1);
        let s2 = g.sin(q2);
        let (s12, _) = self.sin_cos_sum(g, q1, q2);
        // Coriolis and centrifugal terms C(q, dq) dq.
        let l1r2 = g.mul(l1, r2);
        let m2l1r2 = g.mul(m2, l1r2);
        let h = g.mul(m2l1r2, s2);
        let two = g.constant(2.0);
        let dq12 = g.mul(dq1, dq2);
        let t = g.mul(two, dq12);
        let dq2sq = g.powi(dq2, 2);
        let t = g.add(t, dq2sq);
        let ht = g.mul(h, t);
        let cdq1 = g.neg(ht);
        let dq1sq = g.powi(dq1, 2);
        let cdq2 = g.mul(h, dq1sq);
        // Gravity G(q).
        let m1r1 = g.mul(m1, r1);
        let m1gr1 = g.mul(m1r1, grav);
        let g1a = g.mul(m1gr1, s1);
        let l1s1 = g.mul(l1, s1);
        let r2s12 = g.mul(r2, s12);
        let arm = g.add(l1s1, r2s12);
        let m2g = g.mul(m2, grav);
        let g1b = g.mul(m2g, arm);
        let g1s = g.add(g1a, g1b);
        let g1 = g.neg(g1s);
        let g2a = g.mul(m2g, r2s12);
        let g2 = g.neg(g2a);
        // Viscous and smooth Coulomb friction F(dq).
        let k = g.constant(self.friction_slope);
        let mut fric = |b: Id, cf: Id, dq: Id| {
            let bdq = g.mul(b, dq);
            let kdq = g.mul(k, dq);
            let a = g.atan(kdq);
            let c = g.mul(cf, a);
            g.add(bdq, c)
        };
        let f1 = fric(b1, cf1, dq1);
        let f2 = fric(b2, cf2, dq2);
        let [bu1, bu2] = self.bu(g, u);
        let mut rhs = |bu: Id, cdq: Id, gi: Id, fi: Id| {
            let a = g.sub(bu, cdq);
            let b = g.add(a, gi);
            g.sub(b, fi)
        };
        let rhs1 = rhs(bu1, cdq1, g1, f1);
        let rhs2 = rhs(bu2, cdq2, g2, f2);
        // Closed-form inverse of the symmetric 2x2 mass matrix.
        let d1 = g.mul(m11, m22);
        let d2 = g.powi(m12, 2);
        let det = g.sub(d1, d2);
        let one = g.constant(1.0);
        let inv_det = g.div(one, det);
        let a1 = g.mul(m22, rhs1);
        let a2 = g.mul(m12, rhs2);
        let n1 = g.sub(a1, a2);
        let qdd1 = g.mul(n1, inv_det);
        let b1_ = g.mul(m11, rhs2);
        let b2_ = g.mul(m12, rhs1);
        let n2 = g.sub(b1_, b2_);
        let qdd2 = g.mul(n2, inv_det);
        vec![dq1, dq2, qdd1, qdd2]
    }

    /// Total energy `1/2 dq^T M dq + E_pot`.
    pub fn energy(&self, g: &mut Graph, x: &[Id], p: &[Id]) -> Id {
        let [m1, m2, l1, r1, r2, grav] = [
            Param::M1,
            Param::M2,
            Param::L1,
            Param::R1,
            Param::R2,
            Param::G,
        ]
        .map(|k| Self::par(p, k));
        let [[m11, m12], [_, m22]] = self.mass_matrix(g, x, p);
        let (dq1, dq2) = (x[2], x[3]);
        let dq1sq = g.powi(dq1, 2);
        let dq2sq = g.powi(dq2, 2);
        let dq12 = g.mul(dq1, dq2);
        let two = g.constant(2.0);
        let a = g.mul(m11, dq1sq);
        let b0 = g.mul(m12, dq12);
        let b = g.mul(two, b0);
        let c = g.mul(m22, dq2sq);
        let quad = g.sum(&[a, b, c]);
        let half = g.constant(0.5);
        let kin = g.mul(half, quad);
        let c1 = g.cos(x[0]);
        let (_, c12) = self.sin_cos_sum(g, x[0], x[1]);
        let m1r1 = g.mul(m1, r1);
        let m1gr1 = g.mul(m1r1, grav);
        let p1 = g.mul(m1gr1, c1);
        let l1c1 = g.mul(l1, c1);
        let r2c12 = g.mul(r2, c12);
        let arm = g.add(l1c1, r2c12);
        let m2g = g.mul(m2, grav);
        let p2 = g.mul(m2g, arm);
        let pot = g.add(p1, p2);
        g.sub(kin, pot)
    }

    /// The end-effector (tip of link 2) position `(x, y)`; `y` is its height.
    pub fn end_effector(&self, g: &mut Graph, x: &[Id], p: &[Id]) -> [Id; 2] {
        let (l1, l2) = (Self::par(p, Param::L1), Self::par(p, Param::L2));
        let s1 = g.sin(x[0]);
        let c1 = g.cos(x[0]);
        let (s12, c12) = self.sin_cos_sum(g, x[0], x[1]);
        let a = g.mul(l1, s1);
        let b = g.mul(l2, s12);
        let ex = g.add(a, b);
        let c = g.mul(l1, c1);
        let d = g.mul(l2, c12);
        let s = g.add(c, d);
        [ex, g.neg(s)]
    }
}

/// One emitted pendulum module (e.g. `acrobot.rs`) and its options.
#[derive(Clone, Debug)]
pub struct PendulumModule {
    name: String,
    actuation: Actuation,
    rk4_substeps: usize,
    friction_slope: f64,
    angle_sum: AngleSum,
    diff_mode: DiffMode,
    folded: Vec<(Param, f64)>,
}

struct Symbols {
    x: Vec<Id>,
    u: Vec<Id>,
    p: Vec<Id>,
    dt: Id,
    xr: Vec<Id>,
    w: Vec<Id>,
}

impl PendulumModule {
    /// A module named `name` (a Rust identifier) for the given actuation, with default options.
    pub fn new(name: &str, actuation: Actuation) -> Self {
        PendulumModule {
            name: name.to_string(),
            actuation,
            rk4_substeps: DEFAULT_RK4_SUBSTEPS,
            friction_slope: FRICTION_SLOPE,
            angle_sum: AngleSum::default(),
            diff_mode: DiffMode::Auto,
            folded: Vec::new(),
        }
    }

    /// Folds parameter `k` to the value `v`, known at build time: the emitted functions compute
    /// with the constant `v` (terms it zeroes vanish, e.g. the friction of a model without
    /// friction) and ignore `p[k]`; the emitted `FOLDED_PARAMS` lists the folded entries. By
    /// default every parameter is a runtime argument. Folding `k` again replaces the value.
    pub fn fold_param(mut self, k: Param, v: f64) -> Self {
        self.folded.retain(|(f, _)| *f != k);
        self.folded.push((k, v));
        self.folded.sort_by_key(|(f, _)| *f as usize);
        self
    }

    /// The number of RK4 substeps per shooting interval (default [`DEFAULT_RK4_SUBSTEPS`]).
    pub fn rk4_substeps(mut self, n: usize) -> Self {
        self.rk4_substeps = n;
        self
    }

    /// The slope of the smooth Coulomb friction (default [`FRICTION_SLOPE`]).
    pub fn friction_slope(mut self, k: f64) -> Self {
        self.friction_slope = k;
        self
    }

    /// How `sin`/`cos` of `q1 + q2` are computed (default [`AngleSum::Expand`]).
    pub fn angle_sum(mut self, a: AngleSum) -> Self {
        self.angle_sum = a;
        self
    }

    /// The differentiation mode of the Jacobians (default [`DiffMode::Auto`]).
    pub fn diff_mode(mut self, mode: DiffMode) -> Self {
        self.diff_mode = mode;
        self
    }

    /// The module name.
    pub fn name(&self) -> &str {
        &self.name
    }

    fn model(&self) -> DoublePendulum {
        DoublePendulum {
            actuation: self.actuation,
            friction_slope: self.friction_slope,
            angle_sum: self.angle_sum,
        }
    }

    fn symbols(&self, g: &mut Graph, nu: usize) -> Symbols {
        // (Created in this order, so that node numbering, and with it the emitted operand
        // order, does not depend on the folding.)
        let x = g.symbols(SymbolKind::State, NX);
        let u = g.symbols(SymbolKind::Input, nu);
        let mut p = g.symbols(SymbolKind::Param, NP);
        for &(k, v) in &self.folded {
            p[k as usize] = g.constant(v);
        }
        Symbols {
            x,
            u,
            p,
            dt: g.symbol(SymbolKind::TimeStep, 0),
            xr: g.symbols(SymbolKind::Reference, NX),
            w: g.symbols(SymbolKind::Weight, NX),
        }
    }

    fn rk4_graph(&self, g: &mut Graph, s: &Symbols) -> Vec<Id> {
        let m = self.model();
        let (u, p) = (s.u.clone(), s.p.clone());
        rk4(g, &s.x, s.dt, self.rk4_substeps, &mut |g, x| {
            m.dynamics(g, x, &u, &p)
        })
    }

    /// Builds and emits every function; returns the source and the operation counts.
    pub fn emit(&self) -> Result<EmittedModule, CodegenError> {
        crate::emit::check_ident(&self.name)?;
        if self.rk4_substeps == 0 {
            return Err(CodegenError::Config(
                "rk4_substeps must be at least 1".into(),
            ));
        }
        if let Some((k, v)) = self.folded.iter().find(|(_, v)| !v.is_finite()) {
            return Err(CodegenError::Config(format!(
                "folded parameter {k:?} has the non-finite value {v}"
            )));
        }
        let nu = self.actuation.nu();
        let m = self.model();
        let ax = || Arg::array("x", SymbolKind::State, NX);
        let au = || Arg::array("u", SymbolKind::Input, nu);
        let ap = || Arg::array("p", SymbolKind::Param, NP);
        let adt = || Arg::scalar("dt", SymbolKind::TimeStep);
        let cost_args = || {
            vec![
                ax(),
                Arg::array("x_ref", SymbolKind::Reference, NX),
                Arg::array("w", SymbolKind::Weight, NX),
                ap(),
            ]
        };
        let mut items = TokenStream::new();
        let mut reports = Vec::new();
        let mut push = |g: &Graph, f: Function| -> Result<(), CodegenError> {
            let e = emit_function(g, &f)?;
            items.extend(e.tokens);
            reports.push(FunctionReport {
                name: f.name,
                ops: e.ops,
            });
            Ok(())
        };

        // Continuous dynamics.
        let mut g = Graph::new();
        let s = self.symbols(&mut g, nu);
        let f = m.dynamics(&mut g, &s.x, &s.u, &s.p);
        push(
            &g,
            Function {
                name: "dynamics".into(),
                doc: "The continuous dynamics `x_dot = f(x, u, p)`.".into(),
                args: vec![ax(), au(), ap()],
                output: Output::vector(&f),
            },
        )?;

        // Its Jacobians (the linearisation).
        let mut g = Graph::new();
        let s = self.symbols(&mut g, nu);
        let f = m.dynamics(&mut g, &s.x, &s.u, &s.p);
        let mut wrt = s.x.clone();
        wrt.extend_from_slice(&s.u);
        let j = jacobian(&mut g, &f, &wrt, self.diff_mode, &[]);
        let ja: Vec<Vec<Id>> = j.iter().map(|r| r[..NX].to_vec()).collect();
        let jb: Vec<Vec<Id>> = j.iter().map(|r| r[NX..].to_vec()).collect();
        push(
            &g,
            Function {
                name: "dynamics_jacobian".into(),
                doc: "The linearisation of the continuous dynamics: `(d f / d x, d f / d u)`."
                    .into(),
                args: vec![ax(), au(), ap()],
                output: Output::Tuple(vec![Output::matrix(&ja), Output::matrix(&jb)]),
            },
        )?;

        // Mass matrix.
        let mut g = Graph::new();
        let s = self.symbols(&mut g, nu);
        let mm = m.mass_matrix(&mut g, &s.x, &s.p);
        push(
            &g,
            Function {
                name: "mass_matrix".into(),
                doc: "The mass matrix `M(q)` (symmetric).".into(),
                args: vec![ax(), ap()],
                output: Output::matrix(&[mm[0].to_vec(), mm[1].to_vec()]),
            },
        )?;

        // RK4 interval.
        let mut g = Graph::new();
        let s = self.symbols(&mut g, nu);
        let xn = self.rk4_graph(&mut g, &s);
        push(
            &g,
            Function {
                name: "rk4".into(),
                doc: format!(
                    "One shooting interval of length `dt`: {} explicit RK4 step(s) with `u` held.",
                    self.rk4_substeps
                ),
                args: vec![ax(), au(), ap(), adt()],
                output: Output::vector(&xn),
            },
        )?;

        // RK4 interval with sensitivities.
        let mut g = Graph::new();
        let s = self.symbols(&mut g, nu);
        let xn = self.rk4_graph(&mut g, &s);
        let j = jacobian(&mut g, &xn, &wrt_of(&s), self.diff_mode, &xn);
        let ja: Vec<Vec<Id>> = j.iter().map(|r| r[..NX].to_vec()).collect();
        let jb: Vec<Vec<Id>> = j.iter().map(|r| r[NX..].to_vec()).collect();
        push(
            &g,
            Function {
                name: "rk4_sensitivity".into(),
                doc:
                    "[`rk4`] with its sensitivities `A = d x_next / d x` and `B = d x_next / d u`."
                        .into(),
                args: vec![ax(), au(), ap(), adt()],
                output: Output::Struct {
                    ty: "Sensitivity<T, NX, NU>".into(),
                    ctor: "Sensitivity".into(),
                    fields: vec![
                        ("x_next".into(), Output::vector(&xn)),
                        ("a".into(), Output::matrix(&ja)),
                        ("b".into(), Output::matrix(&jb)),
                    ],
                },
            },
        )?;

        // Energy and end effector.
        let mut g = Graph::new();
        let s = self.symbols(&mut g, nu);
        let e = m.energy(&mut g, &s.x, &s.p);
        push(
            &g,
            Function {
                name: "energy".into(),
                doc: "The total energy `1/2 dq^T M dq + E_pot`.".into(),
                args: vec![ax(), ap()],
                output: Output::Scalar(e),
            },
        )?;
        let mut g = Graph::new();
        let s = self.symbols(&mut g, nu);
        let ee = m.end_effector(&mut g, &s.x, &s.p);
        push(
            &g,
            Function {
                name: "end_effector".into(),
                doc: "The end-effector position `(x, y)`; `y` is its height above the shoulder."
                    .into(),
                args: vec![ax(), ap()],
                output: Output::vector(&ee),
            },
        )?;

        // Cost terms.
        for kind in [CostKind::Linear, CostKind::Embedding, CostKind::Energy] {
            let mut g = Graph::new();
            let s = self.symbols(&mut g, nu);
            let (r, w) = kind.residual(&mut g, &m, &s);
            let gn = gauss_newton(&mut g, &r, &w, &s.x, self.diff_mode);
            push(
                &g,
                Function {
                    name: kind.fn_name().into(),
                    doc: kind.doc().into(),
                    args: cost_args(),
                    output: Output::Struct {
                        ty: "StateQuadratic<T, NX>".into(),
                        ctor: "StateQuadratic".into(),
                        fields: vec![
                            ("value".into(), Output::Scalar(gn.value)),
                            ("grad".into(), Output::vector(&gn.grad)),
                            ("hess".into(), Output::matrix(&gn.hess)),
                        ],
                    },
                },
            )?;
        }

        let header = self.module_items(&reports);
        let mut all = header;
        all.extend(items);
        all.extend(model_impl());
        Ok(EmittedModule {
            name: self.name.clone(),
            source: render(all)?,
            functions: reports,
        })
    }

    fn module_items(&self, reports: &[FunctionReport]) -> TokenStream {
        let nu = Literal::usize_unsuffixed(self.actuation.nu());
        let nx = Literal::usize_unsuffixed(NX);
        let np = Literal::usize_unsuffixed(NP);
        let sub = Literal::usize_unsuffixed(self.rk4_substeps);
        let act = match self.actuation {
            Actuation::Acrobot => "acrobot: only the elbow is driven, `B u = (0, u)`",
            Actuation::Pendubot => "pendubot: only the shoulder is driven, `B u = (u, 0)`",
            Actuation::TwoInput => "two inputs: both joints are driven, `B = I`",
        };
        let nu_doc = format!(" Number of inputs ({act}).");
        let counts = crate::emit::op_count_items(reports);
        let folded = self.folded.iter().map(|&(k, v)| {
            let i = Literal::usize_unsuffixed(k as usize);
            let a = Literal::f64_unsuffixed(v.abs());
            if v < 0.0 {
                quote! { (#i, -#a) }
            } else {
                quote! { (#i, #a) }
            }
        });
        quote! {
            use mpc_runtime::{OcpModel, Real, Sensitivity, StateCost, StateQuadratic};
            /// Number of states `(q1, q2, dq1, dq2)`.
            pub const NX: usize = #nx;
            #[doc = #nu_doc]
            pub const NU: usize = #nu;
            /// Number of parameters `p = [m1, m2, l1, l2, r1, r2, I1, I2, b1, b2, cf1, cf2, Ir, gr, g]`.
            pub const NP: usize = #np;
            /// RK4 substeps per shooting interval in [`rk4`] and [`rk4_sensitivity`].
            pub const RK4_SUBSTEPS: usize = #sub;
            /// Parameters folded at build time, as `(index into p, value)`: every function
            /// computes with these values and ignores those entries of `p`.
            pub const FOLDED_PARAMS: &[(usize, f64)] = &[#(#folded),*];
            #counts
        }
    }
}

fn wrt_of(s: &Symbols) -> Vec<Id> {
    let mut w = s.x.clone();
    w.extend_from_slice(&s.u);
    w
}

#[derive(Clone, Copy)]
enum CostKind {
    Linear,
    Embedding,
    Energy,
}

impl CostKind {
    fn fn_name(self) -> &'static str {
        match self {
            CostKind::Linear => "state_cost_linear",
            CostKind::Embedding => "state_cost_embedding",
            CostKind::Energy => "state_cost_energy",
        }
    }
    fn doc(self) -> &'static str {
        match self {
            CostKind::Linear => {
                "Gauss-Newton model of `1/2 r^T W r`, `r = x - x_ref`, `W = diag(w)`."
            }
            CostKind::Embedding => {
                "Gauss-Newton model of `1/2 r^T W r` on the angle embedding\n\
                 `r = (sin q1 - sin q1r, cos q1 - cos q1r, sin q2 - sin q2r, cos q2 - cos q2r,\n\
                 dq1 - dq1r, dq2 - dq2r)`, `W = diag(w0, w0, w1, w1, w2, w3)`."
            }
            CostKind::Energy => {
                "Gauss-Newton model of `1/2 w0 (E(x) - E(x_ref))^2` (total energy `E`)."
            }
        }
    }
    fn residual(self, g: &mut Graph, m: &DoublePendulum, s: &Symbols) -> (Vec<Id>, Vec<Id>) {
        match self {
            CostKind::Linear => {
                let r = s.x.iter().zip(&s.xr).map(|(&a, &b)| g.sub(a, b)).collect();
                (r, s.w.clone())
            }
            CostKind::Embedding => {
                let mut r = Vec::new();
                for i in 0..2 {
                    let (sa, ca) = (g.sin(s.x[i]), g.cos(s.x[i]));
                    let (sb, cb) = (g.sin(s.xr[i]), g.cos(s.xr[i]));
                    r.push(g.sub(sa, sb));
                    r.push(g.sub(ca, cb));
                }
                r.push(g.sub(s.x[2], s.xr[2]));
                r.push(g.sub(s.x[3], s.xr[3]));
                let w = vec![s.w[0], s.w[0], s.w[1], s.w[1], s.w[2], s.w[3]];
                (r, w)
            }
            CostKind::Energy => {
                let e = m.energy(g, &s.x, &s.p);
                let er = m.energy(g, &s.xr, &s.p);
                (vec![g.sub(e, er)], vec![s.w[0]])
            }
        }
    }
}

fn model_impl() -> TokenStream {
    quote! {
        /// This robot with its parameter vector, as an [`OcpModel`].
        #[derive(Clone, Copy, Debug)]
        pub struct Model<T> {
            /// The parameters `p` (see [`NP`]).
            pub p: [T; NP],
        }

        impl<T: Real> Model<T> {
            /// A model with parameters `p`.
            pub const fn new(p: [T; NP]) -> Self {
                Model { p }
            }
        }

        impl<T: Real> OcpModel<T, NX, NU> for Model<T> {
            fn continuous(&self, x: &[T; NX], u: &[T; NU]) -> [T; NX] {
                dynamics(x, u, &self.p)
            }
            fn discrete(&self, x: &[T; NX], u: &[T; NU], dt: T) -> [T; NX] {
                rk4(x, u, &self.p, dt)
            }
            fn discrete_sensitivity(&self, x: &[T; NX], u: &[T; NU], dt: T) -> Sensitivity<T, NX, NU> {
                rk4_sensitivity(x, u, &self.p, dt)
            }
            fn state_cost(
                &self,
                kind: StateCost,
                x: &[T; NX],
                x_ref: &[T; NX],
                w: &[T; NX],
            ) -> StateQuadratic<T, NX> {
                match kind {
                    StateCost::Linear => state_cost_linear(x, x_ref, w, &self.p),
                    StateCost::Embedding => state_cost_embedding(x, x_ref, w, &self.p),
                    StateCost::Energy => state_cost_energy(x, x_ref, w, &self.p),
                }
            }
        }
    }
}

/// The definition of the `OpCount` struct that emitted modules refer to as `crate::OpCount`;
/// [`crate::Builder`] writes it to `op_count.rs`, to be included at the crate root.
pub fn op_count_struct() -> Result<String, CodegenError> {
    render(quote! {
        /// Operation counts of one emitted function.
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
        pub struct OpCount {
            /// Additions and subtractions.
            pub adds: usize,
            /// Multiplications (including squares).
            pub muls: usize,
            /// Divisions.
            pub divs: usize,
            /// Negations.
            pub negs: usize,
            /// Calls of sin, cos, sin_cos (one call per pair), atan and tanh.
            pub trig: usize,
            /// Square roots.
            pub sqrt: usize,
            /// Integer powers other than squares.
            pub powi: usize,
        }

        impl OpCount {
            /// All floating-point operations and calls together.
            pub const fn total(&self) -> usize {
                self.adds + self.muls + self.divs + self.negs + self.trig + self.sqrt + self.powi
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sens_ops(a: Actuation, mode: DiffMode) -> crate::emit::OpCount {
        let e = PendulumModule::new("m", a).diff_mode(mode).emit().unwrap();
        e.functions
            .iter()
            .find(|f| f.name == "rk4_sensitivity")
            .unwrap()
            .ops
    }

    #[test]
    fn diff_mode_op_counts() {
        for a in [Actuation::Acrobot, Actuation::Pendubot, Actuation::TwoInput] {
            let f = sens_ops(a, DiffMode::Forward);
            let r = sens_ops(a, DiffMode::Reverse);
            let auto = sens_ops(a, DiffMode::Auto);
            println!(
                "{a:?}: forward {} ({f:?}), reverse {} ({r:?})",
                f.total(),
                r.total()
            );
            assert_eq!(
                auto.total(),
                f.total().min(r.total()),
                "Auto keeps the smaller one"
            );
        }
    }

    #[test]
    fn dynamics_graph_matches_direct_formula() {
        // Model 1.0-like parameters with friction and motor inertia all non-zero.
        let p = [
            0.52, 0.63, 0.2, 0.3, 0.2, 0.26, 0.032, 0.051, 0.001, 0.002, 0.16, 0.12, 6.3e-5, 6.0,
            9.81,
        ];
        let (x, u) = ([0.3, -0.7, 1.1, -2.0], [0.5, -1.2]);
        let mut g = Graph::new();
        let s = PendulumModule::new("m", Actuation::TwoInput).symbols(&mut g, 2);
        let mut outs = Vec::new();
        for angle_sum in [AngleSum::Expand, AngleSum::Direct] {
            let m = DoublePendulum {
                actuation: Actuation::TwoInput,
                friction_slope: FRICTION_SLOPE,
                angle_sum,
            };
            outs.extend(m.dynamics(&mut g, &s.x, &s.u, &s.p));
        }
        let v = g.eval(&outs, |sy| match sy.kind {
            SymbolKind::State => x[sy.index],
            SymbolKind::Input => u[sy.index],
            SymbolKind::Param => p[sy.index],
            _ => f64::NAN,
        });
        let [m1, m2, l1, _l2, r1, r2, i1, i2, b1, b2, cf1, cf2, ir, gr, gg] = p;
        let (s1, s2, c2, s12) = (x[0].sin(), x[1].sin(), x[1].cos(), (x[0] + x[1]).sin());
        let m11 = i1 + i2 + m2 * l1 * l1 + 2.0 * m2 * l1 * r2 * c2 + gr * gr * ir + ir;
        let m12 = i2 + m2 * l1 * r2 * c2 - gr * ir;
        let m22 = i2 + gr * gr * ir;
        let h = m2 * l1 * r2 * s2;
        let c = [-2.0 * h * x[3] * x[2] - h * x[3] * x[3], h * x[2] * x[2]];
        let gv = [
            -m1 * gg * r1 * s1 - m2 * gg * (l1 * s1 + r2 * s12),
            -m2 * gg * r2 * s12,
        ];
        let fr = [
            b1 * x[2] + cf1 * (100.0 * x[2]).atan(),
            b2 * x[3] + cf2 * (100.0 * x[3]).atan(),
        ];
        let rhs = [u[0] - c[0] + gv[0] - fr[0], u[1] - c[1] + gv[1] - fr[1]];
        let det = m11 * m22 - m12 * m12;
        let qdd = [
            (m22 * rhs[0] - m12 * rhs[1]) / det,
            (m11 * rhs[1] - m12 * rhs[0]) / det,
        ];
        for v in v.chunks(4) {
            assert_eq!(&v[..2], &x[2..]);
            for i in 0..2 {
                let d = (v[2 + i] - qdd[i]).abs();
                assert!(d < 1e-12 * qdd[i].abs(), "{} vs {}", v[2 + i], qdd[i]);
            }
        }
    }
}
