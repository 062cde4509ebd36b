//! The model-agnostic optimal control problem: name the states, inputs and parameters, write the
//! dynamics, cost residuals and constraints as expressions, and [`OcpModule::emit`] writes
//! everything a solver of `mpc-runtime` needs.
//!
//! ```
//! use mpc_codegen::ocp::Ocp;
//!
//! // A damped pendulum on a torque motor: x = (angle, rate), u = (torque), p = (g/l, damping).
//! let ocp = Ocp::new("pendulum");
//! let [theta, omega] = ocp.states(["theta", "omega"]);
//! let [torque] = ocp.inputs(["torque"]);
//! let [g_over_l, damping] = ocp.params(["g_over_l", "damping"]);
//! ocp.dynamics([omega, -g_over_l * theta.sin() - damping * omega + torque]);
//! let module = ocp.build().rk4_substeps(2);
//! let emitted = module.emit().unwrap();
//! assert!(emitted.source.contains("pub const NX: usize = 2;"));
//! assert!(emitted.source.contains("impl<T: Real> OcpModel<T, NX, NU> for Model<T>"));
//! ```
//!
//! Each emitted module holds:
//!
//! - `NX`, `NU`, `NP`, `RK4_SUBSTEPS` and the names `STATE_NAMES`, `INPUT_NAMES`, `PARAM_NAMES`;
//! - `dynamics(x, u, p)`, its Jacobians `dynamics_jacobian(x, u, p)`, one shooting interval
//!   `rk4(x, u, p, dt)` and `rk4_sensitivity(x, u, p, dt)` (the Jacobians `A`, `B` of the
//!   interval, differentiated symbolically through the RK4 stages, or the dynamics' Jacobian
//!   chained through them: [`SensitivityForm`]);
//! - every named output ([`Ocp::output`]) as a function of `(x, p)` or `(x, u, p)`;
//! - one Gauss-Newton state cost term per name the model defines ([`Ocp::state_cost`]),
//!   `state_cost_<name>(x, x_ref, w, p)`, the linear one, `r = x - x_ref`, first (defined unless
//!   the model defines its own `linear`), and their selectors for `OcpDefinition::stage_cost`
//!   and `terminal_cost`: `cost_term::<NAME>` (an `mpc_runtime::CostTerm`), with
//!   `COST_TERM_NAMES` in the same order;
//! - with [`OcpModule::fuse_state_costs`], `rk4_sensitivity_and_state_cost_<name>(x, u, p, dt,
//!   x_ref, w)` for each state cost term that shares work with the interval (both at once, for
//!   `OcpModel::sensitivity_and_state_cost`);
//! - every stage cost term in `(x, u)` ([`Ocp::stage_cost`]) as `<name>(x, u, x_ref, w, p)`
//!   returning an `mpc_runtime::StageQuadratic`, with its selector `cost_term::<NAME>` (after the
//!   state terms') for `OcpDefinition::stage_cost`;
//! - every path constraint `h(x, u)` ([`Ocp::constraint`]) as `<name>(x, u, p)` and
//!   `<name>_jacobian(x, u, p)`, with its dimension `<NAME>_DIM`, and, when there are any, their
//!   total `NH` and `OcpModel::path_constraint` stacking them all (in definition order) for the
//!   solvers: an `OcpDefinition<T, NX, NU, N, NH>` enforces `lh <= h(x_k, u_k) <= uh`;
//! - the operation counts `<FUNCTION>_OPS` and `OP_COUNTS` (`mpc_runtime::OpCount`);
//! - `Model<T>` (the parameter vector) and its `mpc_runtime::OcpModel` implementation.
//!
//! Include it with `mpc_runtime::include_model!("<name>")` inside a `mod`.
//!
//! Expressions ([`Ex`]) borrow the [`Ocp`] they belong to; combining expressions of two
//! different problems is a programming error and panics with a message saying so.

use std::cell::RefCell;
use std::ops::{Add, Div, Mul, Neg, Sub};

use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};

use crate::cost::gauss_newton;
use crate::diff::{jacobian, op_nodes, DiffMode};
use crate::emit::{
    check_ident, emit_function, op_count_items, render, Arg, CodegenError, EmittedModule, Function,
    FunctionReport, Output,
};
use crate::expr::{Graph, Id, Node, Symbol, SymbolKind};
use crate::integrator::{rk4, rk4_sensitivity};

/// Default number of RK4 substeps per shooting interval.
pub const DEFAULT_RK4_SUBSTEPS: usize = 1;

/// The functions every module has; user functions may not take these names.
const BUILT_IN: [&str; 5] = [
    "dynamics",
    "dynamics_jacobian",
    "rk4",
    "rk4_sensitivity",
    "Model",
];

/// The name of the linear least-squares state cost term, `r = x - x_ref`: always the first
/// (`mpc_runtime::CostTerm::LINEAR`), the model's own if it defines one of this name.
const LINEAR_COST: &str = "linear";

/// The emitted function of the state cost term `name`.
fn state_cost_function(name: &str) -> String {
    format!("state_cost_{name}")
}

/// The emitted function of `rk4_sensitivity` together with the state cost term `name`
/// ([`OcpModule::fuse_state_costs`]).
fn fused_function(name: &str) -> String {
    format!("rk4_sensitivity_and_state_cost_{name}")
}

/// A symbolic scalar of an [`Ocp`]: a state, input or parameter, a constant, or an expression
/// built from them with `+ - * /`, unary `-` and the methods below (`a * b.sin() + c`). `f64`
/// operands are constants.
#[derive(Clone, Copy)]
pub struct Ex<'a> {
    ocp: &'a Ocp,
    id: Id,
}

impl std::fmt::Debug for Ex<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Ex({:?})", self.ocp.graph.borrow().node(self.id))
    }
}

impl<'a> Ex<'a> {
    fn unary(self, op: impl FnOnce(&mut Graph, Id) -> Id) -> Self {
        let id = op(&mut self.ocp.graph.borrow_mut(), self.id);
        Ex { ocp: self.ocp, id }
    }

    fn binary(self, other: Ex<'a>, op: impl FnOnce(&mut Graph, Id, Id) -> Id) -> Self {
        assert!(
            std::ptr::eq(self.ocp, other.ocp),
            "expressions of two different problems (`{}` and `{}`) combined",
            self.ocp.name,
            other.ocp.name
        );
        let id = op(&mut self.ocp.graph.borrow_mut(), self.id, other.id);
        Ex { ocp: self.ocp, id }
    }

    /// The node in the problem's graph.
    pub fn id(self) -> Id {
        self.id
    }

    /// `sin self`.
    pub fn sin(self) -> Self {
        self.unary(Graph::sin)
    }

    /// `cos self`.
    pub fn cos(self) -> Self {
        self.unary(Graph::cos)
    }

    /// `atan self`.
    pub fn atan(self) -> Self {
        self.unary(Graph::atan)
    }

    /// `tanh self`.
    pub fn tanh(self) -> Self {
        self.unary(Graph::tanh)
    }

    /// `sqrt self`.
    pub fn sqrt(self) -> Self {
        self.unary(Graph::sqrt)
    }

    /// `self^n`.
    pub fn powi(self, n: i32) -> Self {
        self.unary(|g, a| g.powi(a, n))
    }
}

macro_rules! binary_op {
    ($trait:ident, $method:ident, $graph_fn:ident) => {
        impl<'a> $trait for Ex<'a> {
            type Output = Ex<'a>;
            fn $method(self, rhs: Ex<'a>) -> Ex<'a> {
                self.binary(rhs, Graph::$graph_fn)
            }
        }
        impl<'a> $trait<f64> for Ex<'a> {
            type Output = Ex<'a>;
            fn $method(self, rhs: f64) -> Ex<'a> {
                let c = self.ocp.constant(rhs);
                self.binary(c, Graph::$graph_fn)
            }
        }
        impl<'a> $trait<Ex<'a>> for f64 {
            type Output = Ex<'a>;
            fn $method(self, rhs: Ex<'a>) -> Ex<'a> {
                let c = rhs.ocp.constant(self);
                c.binary(rhs, Graph::$graph_fn)
            }
        }
    };
}

binary_op!(Add, add, add);
binary_op!(Sub, sub, sub);
binary_op!(Mul, mul, mul);
binary_op!(Div, div, div);

impl<'a> Neg for Ex<'a> {
    type Output = Ex<'a>;
    fn neg(self) -> Ex<'a> {
        self.unary(Graph::neg)
    }
}

/// A named function of the model besides the dynamics (e.g. an energy or a position).
#[derive(Clone, Debug)]
pub enum Value {
    /// A scalar.
    Scalar(Id),
    /// A vector.
    Vector(Vec<Id>),
    /// A row-major matrix.
    Matrix(Vec<Vec<Id>>),
}

impl From<Ex<'_>> for Value {
    fn from(e: Ex<'_>) -> Self {
        Value::Scalar(e.id)
    }
}

impl<const N: usize> From<[Ex<'_>; N]> for Value {
    fn from(v: [Ex<'_>; N]) -> Self {
        Value::Vector(v.iter().map(|e| e.id).collect())
    }
}

impl<const R: usize, const C: usize> From<[[Ex<'_>; C]; R]> for Value {
    fn from(m: [[Ex<'_>; C]; R]) -> Self {
        Value::Matrix(m.iter().map(|r| r.iter().map(|e| e.id).collect()).collect())
    }
}

impl Value {
    fn ids(&self) -> Vec<Id> {
        match self {
            Value::Scalar(i) => vec![*i],
            Value::Vector(v) => v.clone(),
            Value::Matrix(m) => m.iter().flatten().copied().collect(),
        }
    }

    /// The same shape over other nodes (`ids` in the order of [`Value::ids`]).
    fn output(&self, ids: &[Id]) -> Output {
        match self {
            Value::Scalar(_) => Output::Scalar(ids[0]),
            Value::Vector(_) => Output::vector(ids),
            Value::Matrix(m) => {
                let cols = m.first().map_or(0, Vec::len);
                Output::matrix(
                    &ids.chunks(cols.max(1))
                        .map(<[Id]>::to_vec)
                        .collect::<Vec<_>>(),
                )
            }
        }
    }
}

#[derive(Clone, Debug)]
struct Named {
    name: String,
    doc: String,
}

impl Named {
    /// The function of this name and doc.
    fn function(&self, args: Vec<Arg>, output: Output) -> Function {
        Function {
            name: self.name.clone(),
            doc: self.doc.clone(),
            args,
            output,
        }
    }
}

#[derive(Clone, Debug)]
struct StateTerm {
    name: String,
    doc: String,
    residuals: Vec<Id>,
    weights: Vec<Id>,
}

#[derive(Clone, Debug, Default)]
struct Spec {
    states: Vec<String>,
    inputs: Vec<String>,
    params: Vec<String>,
    dynamics: Option<Vec<Id>>,
    outputs: Vec<(Named, Value)>,
    costs: Vec<StateTerm>,
    stage_costs: Vec<(Named, Vec<Id>, Vec<Id>)>,
    constraints: Vec<(Named, Vec<Id>)>,
    errors: Vec<String>,
}

/// The definition of an optimal control problem's model: states, inputs, parameters, dynamics,
/// cost residuals, constraints and named outputs. Every method takes `&self`, so that the
/// expressions it hands out can be combined freely; [`Ocp::build`] turns it into an emittable
/// [`OcpModule`].
#[derive(Debug)]
pub struct Ocp {
    name: String,
    graph: RefCell<Graph>,
    spec: RefCell<Spec>,
}

impl Ocp {
    /// A problem whose module is named `name` (a Rust identifier; the file is `<name>.rs`).
    pub fn new(name: &str) -> Self {
        Ocp {
            name: name.to_string(),
            graph: RefCell::new(Graph::new()),
            spec: RefCell::new(Spec::default()),
        }
    }

    fn ex(&self, id: Id) -> Ex<'_> {
        Ex { ocp: self, id }
    }

    fn declare<const N: usize>(&self, kind: SymbolKind, names: [&str; N]) -> [Ex<'_>; N] {
        let mut spec = self.spec.borrow_mut();
        let list = match kind {
            SymbolKind::State => &mut spec.states,
            SymbolKind::Input => &mut spec.inputs,
            _ => &mut spec.params,
        };
        let first = list.len();
        list.extend(names.iter().map(|n| n.to_string()));
        let mut g = self.graph.borrow_mut();
        std::array::from_fn(|i| self.ex(g.symbol(kind, first + i)))
    }

    /// Declares states `x[k..k + N]` (after those declared before) with these names.
    pub fn states<const N: usize>(&self, names: [&str; N]) -> [Ex<'_>; N] {
        self.declare(SymbolKind::State, names)
    }

    /// Declares inputs `u[k..k + N]` with these names.
    pub fn inputs<const N: usize>(&self, names: [&str; N]) -> [Ex<'_>; N] {
        self.declare(SymbolKind::Input, names)
    }

    /// Declares model parameters `p[k..k + N]` (runtime data of `Model`) with these names.
    pub fn params<const N: usize>(&self, names: [&str; N]) -> [Ex<'_>; N] {
        self.declare(SymbolKind::Param, names)
    }

    /// A constant (it must be finite where it reaches emitted code).
    pub fn constant(&self, value: f64) -> Ex<'_> {
        let id = self.graph.borrow_mut().constant(value);
        self.ex(id)
    }

    fn runtime_symbols(&self, kind: SymbolKind) -> Vec<Ex<'_>> {
        let nx = self.spec.borrow().states.len();
        let mut g = self.graph.borrow_mut();
        (0..nx).map(|i| self.ex(g.symbol(kind, i))).collect()
    }

    /// The reference state `x_ref` of the cost terms (one per state declared so far).
    pub fn reference(&self) -> Vec<Ex<'_>> {
        self.runtime_symbols(SymbolKind::Reference)
    }

    /// The weights `w` of the cost terms (one per state declared so far).
    pub fn weights(&self) -> Vec<Ex<'_>> {
        self.runtime_symbols(SymbolKind::Weight)
    }

    /// The continuous dynamics `x_dot = f(x, u, p)`, one expression per state.
    pub fn dynamics<const N: usize>(&self, f: [Ex<'_>; N]) {
        let mut spec = self.spec.borrow_mut();
        if spec.dynamics.is_some() {
            spec.errors.push("the dynamics are defined twice".into());
        }
        spec.dynamics = Some(f.iter().map(|e| e.id).collect());
    }

    /// A named output `name(x, p)` (or `name(x, u, p)` if it reads an input), emitted as a
    /// function with doc comment `doc`: a scalar, an array `[Ex; N]` or a matrix `[[Ex; C]; R]`.
    pub fn output(&self, name: &str, doc: &str, value: impl Into<Value>) {
        let named = Named {
            name: name.to_string(),
            doc: doc.to_string(),
        };
        self.spec.borrow_mut().outputs.push((named, value.into()));
    }

    /// The Gauss-Newton state cost term named `name` (a Rust identifier, `embedding` say):
    /// `1/2 sum_i w_i r_i^2` over the pairs `(r_i, w_i)` of residual and weight, expressions of
    /// the state, [`Ocp::reference`], [`Ocp::weights`] and the parameters. Emitted as
    /// `state_cost_<name>` with doc `doc` and selected by the constant `cost_term::<NAME>` (an
    /// `mpc_runtime::CostTerm`, for `OcpDefinition::stage_cost` and `terminal_cost`); the
    /// model's `OcpModel::state_cost(term, ..)` calls it. The linear term `r = x - x_ref`
    /// (`linear`) is defined unless the model defines its own of that name.
    pub fn state_cost<'a>(&'a self, name: &str, doc: &str, terms: &[(Ex<'a>, Ex<'a>)]) {
        let mut spec = self.spec.borrow_mut();
        if spec.costs.iter().any(|c| c.name == name) {
            spec.errors
                .push(format!("cost term `{name}` is defined twice"));
        }
        spec.costs.push(StateTerm {
            name: name.to_string(),
            doc: doc.to_string(),
            residuals: terms.iter().map(|t| t.0.id).collect(),
            weights: terms.iter().map(|t| t.1.id).collect(),
        });
    }

    /// A Gauss-Newton stage cost term in state and input, `1/2 sum_i w_i r_i^2` over the pairs
    /// `(r_i, w_i)`, expressions of `x`, `u`, [`Ocp::reference`], [`Ocp::weights`] and the
    /// parameters. Emitted as `name(x, u, x_ref, w, p) -> mpc_runtime::StageQuadratic` (value,
    /// gradients and Hessian blocks in `(x, u)`) and selected as the OCP's stage cost by the
    /// constant `cost_term::<NAME>` (its index follows the state terms'); the model's
    /// `OcpModel::stage_term(term, ..)` calls it. Its input residuals are its own: the solvers
    /// add no `1/2 (u - u_ref)' diag(r) (u - u_ref)` to it, as they do to a state term.
    pub fn stage_cost<'a>(&'a self, name: &str, doc: &str, terms: &[(Ex<'a>, Ex<'a>)]) {
        let named = Named {
            name: name.to_string(),
            doc: doc.to_string(),
        };
        self.spec.borrow_mut().stage_costs.push((
            named,
            terms.iter().map(|t| t.0.id).collect(),
            terms.iter().map(|t| t.1.id).collect(),
        ));
    }

    /// A path constraint `lh <= h(x, u) <= uh` (the bounds are runtime data, per stage, in
    /// `OcpDefinition::lh`, `uh`), emitted as `name(x, u, p) -> [T; D]` and
    /// `name_jacobian(x, u, p) -> (dh/dx, dh/du)`; the model's `OcpModel::path_constraint` stacks
    /// every constraint in the order they are defined here (`NH` rows in all).
    pub fn constraint<'a, const NH: usize>(&'a self, name: &str, doc: &str, h: [Ex<'a>; NH]) {
        let named = Named {
            name: name.to_string(),
            doc: doc.to_string(),
        };
        self.spec
            .borrow_mut()
            .constraints
            .push((named, h.iter().map(|e| e.id).collect()));
    }

    /// The finished definition, ready to emit.
    pub fn build(self) -> OcpModule {
        OcpModule {
            name: self.name,
            graph: self.graph.into_inner(),
            spec: self.spec.into_inner(),
            rk4_substeps: DEFAULT_RK4_SUBSTEPS,
            diff_mode: DiffMode::Auto,
            sensitivity: SensitivityForm::Interval,
            fuse_state_costs: false,
            folded: Vec::new(),
        }
    }
}

/// How `rk4_sensitivity` differentiates the shooting interval ([`OcpModule::sensitivity`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SensitivityForm {
    /// Through the whole interval in the module's [`DiffMode`] (the default).
    #[default]
    Interval,
    /// The dynamics' Jacobian built once (in the module's [`DiffMode`]), rebuilt at each stage
    /// state and chained through the RK4 stages ([`rk4_sensitivity`]): about a quarter fewer
    /// operations for the double pendulum (`generated/models/pendulum.rs`). The same
    /// derivatives rounded differently: `x_next` is bit for bit [`Interval`](Self::Interval)'s,
    /// `A` and `B` agree to rounding.
    ChainedStages,
}

/// A finished problem definition and its integrator and differentiation settings; pass it to
/// [`crate::Builder::module`] or call [`OcpModule::emit`].
#[derive(Clone, Debug)]
pub struct OcpModule {
    name: String,
    graph: Graph,
    spec: Spec,
    rk4_substeps: usize,
    diff_mode: DiffMode,
    sensitivity: SensitivityForm,
    fuse_state_costs: bool,
    /// Parameters folded at build time, `(name, value)` in the order given.
    folded: Vec<(String, f64)>,
}

/// The symbols of one emitted function's fresh graph, created in argument order.
struct Symbols {
    x: Vec<Id>,
    u: Vec<Id>,
    p: Vec<Id>,
    dt: Id,
    xr: Vec<Id>,
    w: Vec<Id>,
}

impl From<Ocp> for OcpModule {
    fn from(ocp: Ocp) -> Self {
        ocp.build()
    }
}

impl OcpModule {
    /// The number of RK4 substeps per shooting interval (default [`DEFAULT_RK4_SUBSTEPS`]).
    pub fn rk4_substeps(mut self, n: usize) -> Self {
        self.rk4_substeps = n;
        self
    }

    /// The differentiation mode of the Jacobians (default [`DiffMode::Auto`]).
    pub fn diff_mode(mut self, mode: DiffMode) -> Self {
        self.diff_mode = mode;
        self
    }

    /// How `rk4_sensitivity` differentiates the interval (default
    /// [`SensitivityForm::Interval`]).
    pub fn sensitivity(mut self, form: SensitivityForm) -> Self {
        self.sensitivity = form;
        self
    }

    /// Also emits, for each state cost term that shares work with the shooting interval (the
    /// sines and cosines of the angles, say), `rk4_sensitivity_and_state_cost_<name>(x, u, p,
    /// dt, x_ref, w)`: both at once, what they share computed once, bit for bit the results of
    /// the two; `Model`'s `OcpModel::sensitivity_and_state_cost` calls it, so that the solvers'
    /// linearisation does. Off by default (more code).
    pub fn fuse_state_costs(mut self, fuse: bool) -> Self {
        self.fuse_state_costs = fuse;
        self
    }

    /// Folds the parameter named `name` to `value`, known at build time: every emitted function
    /// computes with the constant (terms it zeroes vanish, for example the friction of a model
    /// without friction) and ignores that entry of `p`; the module's `FOLDED_PARAMS` lists the
    /// folded entries. By default every parameter is a runtime argument. Folding a parameter
    /// again replaces its value; an unknown name or a non-finite value is an error of `emit`.
    pub fn fold_param(mut self, name: &str, value: f64) -> Self {
        self.folded.retain(|(n, _)| n != name);
        self.folded.push((name.to_string(), value));
        self
    }

    /// The folded parameters as `(index into p, value)`, in `p` order.
    fn folded_indices(&self) -> Vec<(usize, f64)> {
        let mut f: Vec<(usize, f64)> = self
            .folded
            .iter()
            .filter_map(|(n, v)| {
                let i = self.spec.params.iter().position(|p| p == n)?;
                Some((i, *v))
            })
            .collect();
        f.sort_by_key(|&(i, _)| i);
        f
    }

    /// The module name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The continuous dynamics evaluated in `f64` (for checks against a hand-written formula).
    pub fn dynamics_at(&self, x: &[f64], u: &[f64], p: &[f64]) -> Vec<f64> {
        let f = self.spec.dynamics.clone().unwrap_or_default();
        let folded = self.folded_indices();
        let param = |i: usize| {
            folded
                .iter()
                .find(|(k, _)| *k == i)
                .map_or(p[i], |(_, v)| *v)
        };
        self.graph.eval(&f, |s| match s.kind {
            SymbolKind::State => x[s.index],
            SymbolKind::Input => u[s.index],
            SymbolKind::Param => param(s.index),
            _ => f64::NAN,
        })
    }

    fn dims(&self) -> (usize, usize, usize) {
        let s = &self.spec;
        (s.states.len(), s.inputs.len(), s.params.len())
    }

    fn symbols(&self, g: &mut Graph) -> Symbols {
        let (nx, nu, np) = self.dims();
        // Every symbol is created, folded or not, so that the node numbering (and with it the
        // emitted operand order) does not depend on the folding.
        let x = g.symbols(SymbolKind::State, nx);
        let u = g.symbols(SymbolKind::Input, nu);
        let mut p = g.symbols(SymbolKind::Param, np);
        for (i, v) in self.folded_indices() {
            p[i] = g.constant(v);
        }
        Symbols {
            x,
            u,
            p,
            dt: g.symbol(SymbolKind::TimeStep, 0),
            xr: g.symbols(SymbolKind::Reference, nx),
            w: g.symbols(SymbolKind::Weight, nx),
        }
    }

    /// Rebuilds `outs` of the definition's graph in `g` (in the definition's order, through the
    /// simplifying constructors), reading the states from `x` and the other symbols from `s`.
    fn import(&self, g: &mut Graph, s: &Symbols, x: &[Id], outs: &[Id]) -> Vec<Id> {
        import_from(&self.graph, g, s, x, outs)
    }

    /// A fresh graph with the symbols and `outs` imported at the symbolic state.
    fn fresh(&self, outs: &[Id]) -> (Graph, Symbols, Vec<Id>) {
        let mut g = Graph::new();
        let s = self.symbols(&mut g);
        let x = s.x.clone();
        let o = self.import(&mut g, &s, &x, outs);
        (g, s, o)
    }
}

/// Rebuilds `outs` of `src` in `g` (in `src`'s order, through the simplifying constructors),
/// reading the states from `x` and the other symbols from `s`.
fn import_from(src: &Graph, g: &mut Graph, s: &Symbols, x: &[Id], outs: &[Id]) -> Vec<Id> {
    let mask = src.reachable(outs);
    let mut map: Vec<Option<Id>> = vec![None; src.len()];
    for (i, &m) in mask.iter().enumerate() {
        if !m {
            continue;
        }
        let c = |a: Id| map[a.index()].expect("children are imported before their parents");
        let new = match src.node(Id::from_index(i)) {
            Node::Const(v) => g.constant(v.value()),
            Node::Sym(Symbol { kind, index }) => match kind {
                SymbolKind::State => x[index],
                SymbolKind::Input => s.u[index],
                SymbolKind::Param => s.p[index],
                SymbolKind::TimeStep => s.dt,
                SymbolKind::Reference => s.xr[index],
                SymbolKind::Weight => s.w[index],
            },
            Node::Add(a, b) => g.add(c(a), c(b)),
            Node::Sub(a, b) => g.sub(c(a), c(b)),
            Node::Mul(a, b) => g.mul(c(a), c(b)),
            Node::Div(a, b) => g.div(c(a), c(b)),
            Node::Neg(a) => g.neg(c(a)),
            Node::Sin(a) => g.sin(c(a)),
            Node::Cos(a) => g.cos(c(a)),
            Node::Atan(a) => g.atan(c(a)),
            Node::Tanh(a) => g.tanh(c(a)),
            Node::Sqrt(a) => g.sqrt(c(a)),
            Node::Powi(a, n) => g.powi(c(a), n),
        };
        map[i] = Some(new);
    }
    outs.iter()
        .map(|o| map[o.index()].expect("outputs are imported"))
        .collect()
}

impl OcpModule {
    fn check(&self) -> Result<Vec<Id>, CodegenError> {
        let cfg = |m: String| Err(CodegenError::Config(format!("model `{}`: {m}", self.name)));
        check_ident(&self.name)?;
        let s = &self.spec;
        if let Some(e) = s.errors.first() {
            return cfg(e.clone());
        }
        if self.rk4_substeps == 0 {
            return cfg("rk4_substeps must be at least 1".into());
        }
        for (n, v) in &self.folded {
            if !s.params.contains(n) {
                return cfg(format!("folds `{n}`, which is not one of its parameters"));
            }
            if !v.is_finite() {
                return cfg(format!("folds parameter `{n}` to the non-finite value {v}"));
            }
        }
        if s.states.is_empty() || s.inputs.is_empty() {
            return cfg("it needs at least one state and one input".into());
        }
        let Some(f) = s.dynamics.clone() else {
            return cfg("the dynamics are not defined".into());
        };
        if f.len() != s.states.len() {
            return cfg(format!(
                "{} states but {} dynamics expressions",
                s.states.len(),
                f.len()
            ));
        }
        for c in &s.costs {
            check_ident(&c.name)?;
        }
        let cost_functions: Vec<String> = self
            .cost_term_names()
            .iter()
            .map(|n| state_cost_function(n))
            .collect();
        let mut names: Vec<&str> = BUILT_IN.to_vec();
        names.extend(cost_functions.iter().map(String::as_str));
        let first_user = names.len();
        for (n, _) in &s.outputs {
            names.push(&n.name);
        }
        for (n, _) in &s.constraints {
            names.push(&n.name);
        }
        for (n, ..) in &s.stage_costs {
            names.push(&n.name);
        }
        for n in &names[first_user..] {
            check_ident(n)?;
        }
        let mut sorted = names.clone();
        sorted.sort_unstable();
        if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
            return cfg(format!("two functions are named `{}`", w[0]));
        }
        for list in [&s.states, &s.inputs, &s.params] {
            let mut l: Vec<&String> = list.iter().collect();
            l.sort_unstable();
            if let Some(w) = l.windows(2).find(|w| w[0] == w[1]) {
                return cfg(format!("two symbols are named `{}`", w[0]));
            }
        }
        let selectors = self.selectors();
        if selectors.len() > usize::from(u8::MAX) + 1 {
            return cfg("more than 256 cost terms".into());
        }
        let mut upper: Vec<String> = selectors.iter().map(|(n, _)| n.to_uppercase()).collect();
        upper.sort_unstable();
        if let Some(w) = upper.windows(2).find(|w| w[0] == w[1]) {
            return cfg(format!(
                "two cost terms are selected by `cost_term::{}`",
                w[0]
            ));
        }
        Ok(f)
    }

    /// The names of the state cost terms in the order of their `CostTerm` indices: `linear`
    /// first, then the others in definition order.
    fn cost_term_names(&self) -> Vec<&str> {
        let mut names = vec![LINEAR_COST];
        let costs = &self.spec.costs;
        names.extend(
            costs
                .iter()
                .map(|c| c.name.as_str())
                .filter(|&n| n != LINEAR_COST),
        );
        names
    }

    /// Every cost term's name and function, in the order of their `CostTerm` indices: the state
    /// terms ([`Self::cost_term_names`]), then the stage terms in `(x, u)` in definition order.
    fn selectors(&self) -> Vec<(&str, String)> {
        let mut all: Vec<(&str, String)> = self
            .cost_term_names()
            .into_iter()
            .map(|n| (n, state_cost_function(n)))
            .collect();
        all.extend(
            self.spec
                .stage_costs
                .iter()
                .map(|(n, ..)| (n.name.as_str(), n.name.clone())),
        );
        all
    }

    /// The graph of one shooting interval with its sensitivities `(x_next, A, B)`, for the
    /// dynamics `f` of the definition's graph, in the module's [`SensitivityForm`]. Either way
    /// `x_next` is the same nodes as `rk4`'s.
    #[allow(clippy::type_complexity)]
    fn interval_sensitivity(
        &self,
        f: &[Id],
    ) -> (Graph, Symbols, Vec<Id>, Vec<Vec<Id>>, Vec<Vec<Id>>) {
        let (nx, nu, _) = self.dims();
        let split = |j: &[Vec<Id>]| -> (Vec<Vec<Id>>, Vec<Vec<Id>>) {
            (
                j.iter().map(|r| r[..nx].to_vec()).collect(),
                j.iter().map(|r| r[nx..].to_vec()).collect(),
            )
        };
        let mut g = Graph::new();
        let s = self.symbols(&mut g);
        let (xn, jac) = match self.sensitivity {
            SensitivityForm::Interval => {
                let xn = rk4(&mut g, &s.x, s.dt, self.rk4_substeps, &mut |g, x| {
                    self.import(g, &s, x, f)
                });
                let wrt: Vec<Id> = s.x.iter().chain(&s.u).copied().collect();
                let jac = jacobian(&mut g, &xn, &wrt, self.diff_mode, &xn);
                (xn, jac)
            }
            SensitivityForm::ChainedStages => {
                // The dynamics with its Jacobian in (a copy of) the definition's graph,
                // imported at each stage state.
                let mut dg = self.graph.clone();
                let mut dwrt = dg.symbols(SymbolKind::State, nx);
                dwrt.extend(dg.symbols(SymbolKind::Input, nu));
                let jf = jacobian(&mut dg, f, &dwrt, self.diff_mode, f);
                let mut both: Vec<Id> = f.to_vec();
                both.extend(jf.iter().flatten());
                rk4_sensitivity(&mut g, &s.x, nu, s.dt, self.rk4_substeps, &mut |g, x| {
                    let v = import_from(&dg, g, &s, x, &both);
                    let (k, j) = v.split_at(nx);
                    (k.to_vec(), j.chunks(nx + nu).map(<[Id]>::to_vec).collect())
                })
            }
        };
        let (a, b) = split(&jac);
        (g, s, xn, a, b)
    }

    /// Builds and emits every function; returns the source and the operation counts.
    pub fn emit(&self) -> Result<EmittedModule, CodegenError> {
        let f = self.check()?;
        let (nx, nu, np) = self.dims();
        let ax = || Arg::array("x", SymbolKind::State, nx);
        let au = || Arg::array("u", SymbolKind::Input, nu);
        let ap = || Arg::array("p", SymbolKind::Param, np);
        let adt = || Arg::scalar("dt", SymbolKind::TimeStep);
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
        let split = |j: &[Vec<Id>]| -> (Vec<Vec<Id>>, Vec<Vec<Id>>) {
            (
                j.iter().map(|r| r[..nx].to_vec()).collect(),
                j.iter().map(|r| r[nx..].to_vec()).collect(),
            )
        };
        let wrt = |s: &Symbols| -> Vec<Id> { s.x.iter().chain(&s.u).copied().collect() };

        let (g, _, fx) = self.fresh(&f);
        push(
            &g,
            Function {
                name: "dynamics".into(),
                doc: "The continuous dynamics `x_dot = f(x, u, p)`.".into(),
                args: vec![ax(), au(), ap()],
                output: Output::vector(&fx),
            },
        )?;

        let (mut g, s, fx) = self.fresh(&f);
        let (ja, jb) = split(&jacobian(&mut g, &fx, &wrt(&s), self.diff_mode, &[]));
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

        let interval = |g: &mut Graph, s: &Symbols| -> Vec<Id> {
            rk4(g, &s.x, s.dt, self.rk4_substeps, &mut |g, x| {
                self.import(g, s, x, &f)
            })
        };
        let mut g = Graph::new();
        let s = self.symbols(&mut g);
        let xn = interval(&mut g, &s);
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

        let (sens_graph, sens_symbols, xn, a, b) = self.interval_sensitivity(&f);
        let sensitivity = Output::Sensitivity { x_next: xn, a, b };
        push(
            &sens_graph,
            Function {
                name: "rk4_sensitivity".into(),
                doc:
                    "[`rk4`] with its sensitivities `A = d x_next / d x` and `B = d x_next / d u`."
                        .into(),
                args: vec![ax(), au(), ap(), adt()],
                output: sensitivity.clone(),
            },
        )?;

        for (n, value) in &self.spec.outputs {
            let (g, s, o) = self.fresh(&value.ids());
            let mut args = vec![ax()];
            if uses_input(&g, &o, &s) {
                args.push(au());
            }
            args.push(ap());
            push(&g, n.function(args, value.output(&o)))?;
        }

        let cost_args = || {
            vec![
                ax(),
                Arg::array("x_ref", SymbolKind::Reference, nx),
                Arg::array("w", SymbolKind::Weight, nx),
                ap(),
            ]
        };
        // The state cost terms emitted together with the interval (`fuse_state_costs`).
        let mut fused_terms: Vec<String> = Vec::new();
        for name in self.cost_term_names() {
            let (mut g, s, r, w, doc) = match self.spec.costs.iter().find(|c| c.name == name) {
                Some(c) => {
                    let mut all = c.residuals.clone();
                    all.extend_from_slice(&c.weights);
                    let (g, s, o) = self.fresh(&all);
                    let (r, w) = o.split_at(c.residuals.len());
                    (g, s, r.to_vec(), w.to_vec(), c.doc.clone())
                }
                None => {
                    let mut g = Graph::new();
                    let s = self.symbols(&mut g);
                    let r = s.x.iter().zip(&s.xr).map(|(&a, &b)| g.sub(a, b)).collect();
                    let w = s.w.clone();
                    let doc =
                        "Gauss-Newton model of `1/2 r^T W r`, `r = x - x_ref`, `W = diag(w)`.";
                    (g, s, r, w, doc.to_string())
                }
            };
            if uses_input(&g, &r, &s) || uses_input(&g, &w, &s) {
                return Err(CodegenError::Config(format!(
                    "model `{}`: cost term `{name}` reads an input; state cost terms are \
                     functions of x, x_ref, w and p",
                    self.name
                )));
            }
            let gn = gauss_newton(&mut g, &r, &w, &s.x, self.diff_mode);
            let quadratic = Output::StateQuadratic {
                value: gn.value,
                grad: gn.grad,
                hess: gn.hess,
            };
            if self.fuse_state_costs {
                // The term rebuilt in the interval's graph: what the two share is computed once.
                let mut fg = sens_graph.clone();
                let mut ids = Vec::new();
                quadratic.ids(&mut ids);
                let fused = import_from(&g, &mut fg, &sens_symbols, &sens_symbols.x, &ids);
                let mut sens_ids = Vec::new();
                sensitivity.ids(&mut sens_ids);
                let mut all = sens_ids.clone();
                all.extend_from_slice(&fused);
                if op_nodes(&fg, &all) < op_nodes(&sens_graph, &sens_ids) + op_nodes(&g, &ids) {
                    let mut args = vec![ax(), au(), ap(), adt()];
                    args.extend(cost_args().into_iter().skip(1).filter(|a| a.name != "p"));
                    push(
                        &fg,
                        Function {
                            name: fused_function(name),
                            doc: format!(
                                "[`rk4_sensitivity`] and [`{}`] at the same `x`, computing what they\n\
                                 share once (bit for bit their results).",
                                state_cost_function(name)
                            ),
                            args,
                            output: Output::Tuple(vec![
                                sensitivity.clone(),
                                quadratic.with_ids(&fused),
                            ]),
                        },
                    )?;
                    fused_terms.push(name.to_string());
                }
            }
            push(
                &g,
                Function {
                    name: state_cost_function(name),
                    doc,
                    args: cost_args(),
                    output: quadratic,
                },
            )?;
        }

        for (n, r, w) in &self.spec.stage_costs {
            let all: Vec<Id> = r.iter().chain(w).copied().collect();
            let (mut g, s, o) = self.fresh(&all);
            let (r, w) = o.split_at(r.len());
            let gn = gauss_newton(&mut g, r, w, &wrt(&s), self.diff_mode);
            let (grad_x, grad_u) = gn.grad.split_at(nx);
            let (hess_x, hess_u) = gn.hess.split_at(nx);
            let (hess_xx, hess_xu) = split(hess_x);
            let (_, hess_uu) = split(hess_u);
            let mut args = cost_args();
            args.insert(1, au());
            let output = Output::StageQuadratic {
                value: gn.value,
                grad_x: grad_x.to_vec(),
                grad_u: grad_u.to_vec(),
                hess_xx,
                hess_xu,
                hess_uu,
            };
            push(&g, n.function(args, output))?;
        }

        for (n, h) in &self.spec.constraints {
            let (g, _, o) = self.fresh(h);
            push(&g, n.function(vec![ax(), au(), ap()], Output::vector(&o)))?;
            let (mut g, s, o) = self.fresh(h);
            let (jx, ju) = split(&jacobian(&mut g, &o, &wrt(&s), self.diff_mode, &[]));
            push(
                &g,
                Function {
                    name: format!("{}_jacobian", n.name),
                    doc: format!("The Jacobians `(d h / d x, d h / d u)` of [`{}`].", n.name),
                    args: vec![ax(), au(), ap()],
                    output: Output::Tuple(vec![Output::matrix(&jx), Output::matrix(&ju)]),
                },
            )?;
        }

        let mut all = self.module_items(&reports);
        all.extend(items);
        all.extend(self.model_impl(&fused_terms));
        Ok(EmittedModule {
            name: self.name.clone(),
            source: render(all)?,
            functions: reports,
        })
    }

    fn module_items(&self, reports: &[FunctionReport]) -> TokenStream {
        let (nx, nu, np) = self.dims();
        let s = &self.spec;
        let names = |l: &[String]| l.join(", ");
        let nx_doc = format!(" Number of states `x = ({})`.", names(&s.states));
        let nu_doc = format!(" Number of inputs `u = ({})`.", names(&s.inputs));
        let np_doc = format!(" Number of parameters `p = [{}]`.", names(&s.params));
        let [nx, nu, np, sub] = [nx, nu, np, self.rk4_substeps].map(Literal::usize_unsuffixed);
        let (xs, us, ps) = (&s.states, &s.inputs, &s.params);
        let dims = s.constraints.iter().map(|(n, h)| {
            let c = format_ident!("{}_DIM", n.name.to_uppercase());
            let doc = format!(" Dimension of the constraint [`{}`].", n.name);
            let d = Literal::usize_unsuffixed(h.len());
            quote!(#[doc = #doc] pub const #c: usize = #d;)
        });
        let nh = (!s.constraints.is_empty()).then(|| {
            let total = Literal::usize_unsuffixed(s.constraints.iter().map(|c| c.1.len()).sum());
            quote! {
                /// Rows of all path constraints together (`OcpModel::path_constraint`).
                pub const NH: usize = #total;
            }
        });
        let counts = op_count_items(reports);
        let folded = self.folded_indices().into_iter().map(|(i, v)| {
            let i = Literal::usize_unsuffixed(i);
            let a = Literal::f64_unsuffixed(v.abs());
            if v < 0.0 {
                quote! { (#i, -#a) }
            } else {
                quote! { (#i, #a) }
            }
        });
        let all = self.selectors();
        let terms = all.iter().map(|(n, _)| n);
        let k = Literal::usize_unsuffixed(all.len());
        let selectors = all.iter().enumerate().map(|(i, (n, f))| {
            let c = format_ident!("{}", n.to_uppercase());
            let doc = format!(" Selects [`{f}`](super::{f}).");
            let i = Literal::u8_unsuffixed(i as u8);
            quote!(#[doc = #doc] pub const #c: CostTerm = CostTerm::new(#i);)
        });
        let cost_terms = quote! {
            /// The cost terms' names (the state terms, then the stage terms in `(x, u)`), in the
            /// order of their `CostTerm` indices.
            pub const COST_TERM_NAMES: [&str; #k] = [#(#terms),*];
            /// The selectors of the cost terms (`OcpDefinition::stage_cost`, `terminal_cost`),
            /// one per name in [`COST_TERM_NAMES`].
            pub mod cost_term {
                use mpc_runtime::CostTerm;
                #(#selectors)*
            }
        };
        quote! {
            use mpc_runtime::{CostTerm, OcpModel, Real, Sensitivity, StateQuadratic};
            #[doc = #nx_doc]
            pub const NX: usize = #nx;
            #[doc = #nu_doc]
            pub const NU: usize = #nu;
            #[doc = #np_doc]
            pub const NP: usize = #np;
            /// RK4 substeps per shooting interval in [`rk4`] and [`rk4_sensitivity`].
            pub const RK4_SUBSTEPS: usize = #sub;
            /// The state names, in `x` order.
            pub const STATE_NAMES: [&str; NX] = [#(#xs),*];
            /// The input names, in `u` order.
            pub const INPUT_NAMES: [&str; NU] = [#(#us),*];
            /// The parameter names, in `p` order.
            pub const PARAM_NAMES: [&str; NP] = [#(#ps),*];
            /// Parameters folded at build time, as `(index into p, value)`: every function
            /// computes with these values and ignores those entries of `p`.
            pub const FOLDED_PARAMS: &[(usize, f64)] = &[#(#folded),*];
            #(#dims)*
            #nh
            #cost_terms
            #counts
        }
    }

    fn model_impl(&self, fused_terms: &[String]) -> TokenStream {
        let arms = self
            .cost_term_names()
            .into_iter()
            .enumerate()
            .map(|(i, n)| {
                let f = format_ident!("{}", state_cost_function(n));
                let i = Literal::usize_unsuffixed(i);
                quote!(#i => #f(x, x_ref, w, &self.p),)
            });
        let first = self.cost_term_names().len();
        let stage = &self.spec.stage_costs;
        let stage_arms = stage.iter().enumerate().map(|(i, (n, ..))| {
            let f = format_ident!("{}", n.name);
            let i = Literal::usize_unsuffixed(first + i);
            quote!(#i => Some(#f(x, u, x_ref, w, &self.p)),)
        });
        let fused_arms = self
            .cost_term_names()
            .into_iter()
            .enumerate()
            .filter(|(_, n)| fused_terms.iter().any(|f| f == n))
            .map(|(i, n)| {
                let f = format_ident!("{}", fused_function(n));
                let i = Literal::usize_unsuffixed(i);
                quote!(#i => Some(#f(x, u, &self.p, dt, x_ref, w)),)
            })
            .collect::<Vec<_>>();
        let fused = (!fused_arms.is_empty()).then(|| {
            quote! {
                const FUSED_STATE_COSTS: bool = true;
                // Inlined into the linearisation, which then calls the fused function of a
                // term that has one and otherwise does what it does without.
                #[inline(always)]
                fn sensitivity_and_state_cost(
                    &self,
                    term: CostTerm,
                    x: &[T; NX],
                    u: &[T; NU],
                    dt: T,
                    x_ref: &[T; NX],
                    w: &[T; NX],
                ) -> Option<(Sensitivity<T, NX, NU>, StateQuadratic<T, NX>)> {
                    match term.index() {
                        #(#fused_arms)*
                        _ => None,
                    }
                }
            }
        });
        let stage_count = Literal::usize_unsuffixed(stage.len());
        let state_count = Literal::usize_unsuffixed(first);
        let stage_term = (!stage.is_empty()).then(|| {
            quote! {
                fn stage_terms(&self) -> usize {
                    #stage_count
                }
                fn stage_term(
                    &self,
                    term: CostTerm,
                    x: &[T; NX],
                    u: &[T; NU],
                    x_ref: &[T; NX],
                    w: &[T; NX],
                ) -> Option<mpc_runtime::StageQuadratic<T, NX, NU>> {
                    match term.index() {
                        #(#stage_arms)*
                        _ => None,
                    }
                }
            }
        });
        let undefined = quote! {
            /// The value of a cost term the model does not define: NaN, which every solver
            /// reports as `NlpStatus::NanDetected` (the solvers refuse such a term up front).
            fn undefined_cost<T: Real>() -> StateQuadratic<T, NX> {
                let nan = T::lit(f64::NAN);
                StateQuadratic { value: nan, grad: [nan; NX], hess: [[nan; NX]; NX] }
            }
        };
        let stacked = self.spec.constraints.iter().map(|(n, _)| {
            let f = format_ident!("{}", n.name);
            let fj = format_ident!("{}_jacobian", n.name);
            let dim = format_ident!("{}_DIM", n.name.to_uppercase());
            quote! {
                let h = #f(x, u, &self.p);
                let (jx, ju) = #fj(x, u, &self.p);
                for (j, v) in h.into_iter().enumerate() {
                    let i = row + j;
                    if i < NC {
                        c.h[i] = v;
                        c.dh_dx[i] = jx[j];
                        c.dh_du[i] = ju[j];
                    }
                }
                row += #dim;
            }
        });
        let path_constraint = (!self.spec.constraints.is_empty()).then(|| {
            quote! {
                fn path_constraint<const NC: usize>(
                    &self,
                    x: &[T; NX],
                    u: &[T; NU],
                ) -> Option<mpc_runtime::PathConstraint<T, NX, NU, NC>> {
                    if NC != NH {
                        return None;
                    }
                    let mut c = mpc_runtime::PathConstraint::zero();
                    let mut row = 0;
                    #(#stacked)*
                    let _ = row;
                    Some(c)
                }
            }
        });
        quote! {
            #undefined

            /// This model with its parameter vector, as an [`OcpModel`].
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
                fn cost_terms(&self) -> usize {
                    #state_count
                }
                fn state_cost(
                    &self,
                    term: CostTerm,
                    x: &[T; NX],
                    x_ref: &[T; NX],
                    w: &[T; NX],
                ) -> StateQuadratic<T, NX> {
                    match term.index() {
                        #(#arms)*
                        _ => undefined_cost(),
                    }
                }
                #fused
                #stage_term
                #path_constraint
                fn parameters<const N: usize>(&self) -> Option<[T; N]> {
                    if N != NP {
                        return None;
                    }
                    let mut p = [T::ZERO; N];
                    p.copy_from_slice(&self.p);
                    Some(p)
                }
                fn set_parameters<const N: usize>(&mut self, p: &[T; N]) -> bool {
                    // The folded entries are constants in the code above: only their own
                    // values are accepted.
                    let fits = N == NP && FOLDED_PARAMS.iter().all(|&(i, v)| p[i] == T::lit(v));
                    if fits {
                        self.p.copy_from_slice(p);
                    }
                    fits
                }
            }
        }
    }
}

/// True when any of `outs` reads an input symbol of `s`.
fn uses_input(g: &Graph, outs: &[Id], s: &Symbols) -> bool {
    let mask = g.reachable(outs);
    s.u.iter().any(|u| mask[u.index()])
}
