//! The interface between a generated model and the solvers.
//!
//! A model crate (see `generated`) implements [`OcpModel`] for each robot. Dimensions are const
//! generics: `NX` states and `NU` inputs. Shooting-interval lengths are runtime data, so uniform
//! and non-uniform grids use the same functions.

use crate::real::Real;

/// One discretised shooting interval: the next state and its sensitivities.
#[derive(Clone, Copy, Debug)]
pub struct Sensitivity<T, const NX: usize, const NU: usize> {
    /// `x_next = F(x, u, dt)`.
    pub x_next: [T; NX],
    /// `A[i][j] = d x_next[i] / d x[j]`.
    pub a: [[T; NX]; NX],
    /// `B[i][j] = d x_next[i] / d u[j]`.
    pub b: [[T; NU]; NX],
}

/// A Gauss-Newton quadratic model of a state cost term `1/2 r(x)^T W r(x)`:
/// `value = 1/2 r^T W r`, `grad = J^T W r`, `hess = J^T W J`.
#[derive(Clone, Copy, Debug)]
pub struct StateQuadratic<T, const NX: usize> {
    /// Cost value.
    pub value: T,
    /// Gradient with respect to the state.
    pub grad: [T; NX],
    /// Gauss-Newton Hessian with respect to the state.
    pub hess: [[T; NX]; NX],
}

/// A Gauss-Newton quadratic model of a stage cost term `1/2 r(x, u)^T W r(x, u)` in state and
/// input (emitted by `mpc-codegen` for `Ocp::stage_cost`): `value = 1/2 r^T W r`, gradients
/// `J^T W r` and Hessian blocks of `J^T W J`, `J = (d r / d x, d r / d u)`.
#[derive(Clone, Copy, Debug)]
pub struct StageQuadratic<T, const NX: usize, const NU: usize> {
    /// Cost value.
    pub value: T,
    /// Gradient with respect to the state.
    pub grad_x: [T; NX],
    /// Gradient with respect to the input.
    pub grad_u: [T; NU],
    /// State-state block of the Gauss-Newton Hessian.
    pub hess_xx: [[T; NX]; NX],
    /// State-input block: `hess_xu[i][j] = d^2 / d x_i d u_j`.
    pub hess_xu: [[T; NU]; NX],
    /// Input-input block.
    pub hess_uu: [[T; NU]; NU],
}

/// The path constraints `h(x, u)` of a model (all of them, stacked in the order the model
/// defines them) and their Jacobians, at one point.
#[derive(Clone, Copy, Debug)]
pub struct PathConstraint<T, const NX: usize, const NU: usize, const NC: usize> {
    /// `h(x, u)`.
    pub h: [T; NC],
    /// `dh_dx[r][j] = d h_r / d x_j`.
    pub dh_dx: [[T; NX]; NC],
    /// `dh_du[r][j] = d h_r / d u_j`.
    pub dh_du: [[T; NU]; NC],
}

impl<T: Real, const NX: usize, const NU: usize, const NC: usize> PathConstraint<T, NX, NU, NC> {
    /// All zero.
    pub fn zero() -> Self {
        Self {
            h: [T::ZERO; NC],
            dh_dx: [[T::ZERO; NX]; NC],
            dh_du: [[T::ZERO; NU]; NC],
        }
    }
}

/// A cost term of a model: the index of one of its Gauss-Newton cost terms, the state terms
/// first (`0..cost_terms()`, [`OcpModel::state_cost`]), then the stage terms in `(x, u)`
/// (`cost_terms()..cost_terms() + stage_terms()`, [`OcpModel::stage_term`]). `mpc-codegen`
/// emits one constant per term the model names, in the model's module `cost_term`
/// (`cost_term::EMBEDDING` for a term named `embedding`); index 0, [`CostTerm::LINEAR`], is the
/// linear least squares on `x - x_ref`, which every emitted model has unless it defines its own
/// `linear` term. The terminal cost takes a state term, the stage cost either kind; a term the
/// model does not have makes every solve return `NlpStatus::InvalidInput`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Hash)]
pub struct CostTerm(u8);

impl CostTerm {
    /// The linear least-squares term on `x - x_ref` (weights per state), index 0.
    pub const LINEAR: CostTerm = CostTerm(0);

    /// The term of index `index` in the model's definition order (what emitted code uses).
    pub const fn new(index: u8) -> Self {
        CostTerm(index)
    }

    /// The index of this term in the model's definition order.
    pub const fn index(self) -> usize {
        self.0 as usize
    }
}

/// A discretised model with Gauss-Newton cost terms, as emitted by the code generator.
pub trait OcpModel<T: Real, const NX: usize, const NU: usize> {
    /// Whether [`sensitivity_and_state_cost`](Self::sensitivity_and_state_cost) computes some
    /// state cost terms together with the interval (default: no, and the solvers' linearisation
    /// is then exactly the two calls, at no cost for asking).
    const FUSED_STATE_COSTS: bool = false;

    /// The continuous dynamics `x_dot = f(x, u)`.
    fn continuous(&self, x: &[T; NX], u: &[T; NU]) -> [T; NX];
    /// One shooting interval of length `dt` (explicit RK4 with the generated number of substeps).
    fn discrete(&self, x: &[T; NX], u: &[T; NU], dt: T) -> [T; NX];
    /// One shooting interval with the sensitivities with respect to state and input.
    fn discrete_sensitivity(&self, x: &[T; NX], u: &[T; NU], dt: T) -> Sensitivity<T, NX, NU>;
    /// The number of state cost terms the model defines: the terms of index
    /// `0..cost_terms()` are valid arguments of [`state_cost`](Self::state_cost).
    fn cost_terms(&self) -> usize;

    /// The Gauss-Newton model of the state cost term `term` around `x`, with reference `x_ref`
    /// and weights `w` (`term` is one of the model's: [`cost_terms`](Self::cost_terms)).
    fn state_cost(
        &self,
        term: CostTerm,
        x: &[T; NX],
        x_ref: &[T; NX],
        w: &[T; NX],
    ) -> StateQuadratic<T, NX>;

    /// [`discrete_sensitivity`](Self::discrete_sensitivity) and [`state_cost`](Self::state_cost)
    /// at the same `x`, what the linearisation needs at a node, when the model computes the two
    /// together for the state cost term `term` (what they share once; the results must be
    /// those of the two calls): `mpc-codegen` emits this for the terms that share work with the
    /// interval, with `OcpModule::fuse_state_costs`. `None` (the default) otherwise, and the
    /// solvers make the two calls. The solvers ask only models with
    /// [`FUSED_STATE_COSTS`](Self::FUSED_STATE_COSTS).
    #[inline]
    #[allow(clippy::type_complexity)]
    fn sensitivity_and_state_cost(
        &self,
        _term: CostTerm,
        _x: &[T; NX],
        _u: &[T; NU],
        _dt: T,
        _x_ref: &[T; NX],
        _w: &[T; NX],
    ) -> Option<(Sensitivity<T, NX, NU>, StateQuadratic<T, NX>)> {
        None
    }

    /// The number of stage cost terms in `(x, u)` the model defines (`Ocp::stage_cost`), whose
    /// indices follow the state terms': `cost_terms()..cost_terms() + stage_terms()`. Default:
    /// none.
    fn stage_terms(&self) -> usize {
        0
    }

    /// The Gauss-Newton model of the stage cost term `term` in `(x, u)` (its own input
    /// residuals included), with reference `x_ref` and weights `w`, when `term` is one of the
    /// model's stage terms; `None` otherwise (the default), in which case the solvers' stage
    /// cost is the state term `term` plus `1/2 (u - u_ref)' diag(r) (u - u_ref)`.
    fn stage_term(
        &self,
        _term: CostTerm,
        _x: &[T; NX],
        _u: &[T; NU],
        _x_ref: &[T; NX],
        _w: &[T; NX],
    ) -> Option<StageQuadratic<T, NX, NU>> {
        None
    }

    /// The model's path constraints `h(x, u)` with their Jacobians when it has exactly `NC`
    /// rows of them (`mpc-codegen` emits this for `Ocp::constraint`), `None` otherwise (the
    /// default: no path constraints). The solvers ask for the `NC` of their
    /// [`OcpDefinition`](crate::nlp::OcpDefinition) and report a mismatch as
    /// `NlpStatus::InvalidInput`.
    fn path_constraint<const NC: usize>(
        &self,
        _x: &[T; NX],
        _u: &[T; NU],
    ) -> Option<PathConstraint<T, NX, NU, NC>> {
        None
    }

    /// One shooting interval with the constant input disturbance `d` (`ND` of them, each
    /// added where the model says, for example to the torque of a joint) in place of the
    /// model's own, with the sensitivities with respect to state and input and
    /// `D[i][j] = d x_next[i] / d d[j]`. `None` (the default) when the model takes no
    /// disturbance of dimension `ND`: an offset-free estimator needs it.
    #[allow(clippy::type_complexity)]
    fn disturbed_sensitivity<const ND: usize>(
        &self,
        _x: &[T; NX],
        _u: &[T; NU],
        _d: &[T; ND],
        _dt: T,
    ) -> Option<(Sensitivity<T, NX, NU>, [[T; ND]; NX])> {
        None
    }

    /// Sets the constant disturbance (dimension `ND`) every later evaluation adds; `false`
    /// (the default) when the model takes none of that dimension.
    fn set_disturbance<const ND: usize>(&mut self, _d: &[T; ND]) -> bool {
        false
    }

    /// The model's runtime parameter vector when it has `NP` of them (`mpc-codegen` emits this
    /// for every model); `None` (the default) otherwise.
    fn parameters<const NP: usize>(&self) -> Option<[T; NP]> {
        None
    }

    /// Replaces the parameter vector for every later evaluation (online identification);
    /// `false`, changing nothing, when the model has not `NP` parameters or cannot take these:
    /// a module with parameters folded at build time refuses other values for them.
    fn set_parameters<const NP: usize>(&mut self, _p: &[T; NP]) -> bool {
        false
    }
}
