//! Nonlinear OCP solvers: SQP, SQP-RTI and DDP, on a multiple-shooting discretisation.
//!
//! The NLP, for a model `F` (one shooting interval) with `N` intervals of lengths `dt_k`:
//!
//! ```text
//! min  sum_k s_k ( l(x_k; x_ref_k, Q) + 1/2 (u_k - u_ref_k)' diag(R) (u_k - u_ref_k) )
//!      + l_N(x_N; x_ref_N, Q_N)
//! s.t. x_{k+1} = F(x_k, u_k, dt_k),  x_0 = x0,
//!      lbu_k <= u_k <= ubu_k,  lbx_k <= x_k <= ubx_k (k = 1..N-1),  lbx_N <= x_N <= ubx_N,
//!      lh_k <= h(x_k, u_k) <= uh_k (k = 0..N-1)
//! ```
//!
//! References and bounds are per node ([`OcpDefinition`]; `set_*` helpers set every node).
//!
//! where `l` is a Gauss-Newton state cost term of the model's ([`CostTerm`]), `s_k` the per-node scaling and `h`
//! the model's `NC` path constraints ([`OcpModel::path_constraint`]; `NC = 0` by default), hard
//! or soft ([`OcpDefinition::soft_h`], with the soft bounds' penalties).
//!
//! SQP and SQP-RTI handle path constraints (their QPs carry them as general rows). DDP does not:
//! [`ddp::DdpSolver`] takes an `OcpDefinition` without path constraints only (`NC = 0`), so a
//! problem with them is refused at compile time.

#[cfg(feature = "ddp")]
pub mod ddp;
pub mod rti;
pub mod solver;
pub mod sqp;

pub use solver::NlpSolver;

use crate::problem::{CostTerm, OcpModel, StateQuadratic};
use crate::qp::dense::{add_to, all_finite, sums_finite};
use crate::qp::{OcpQp, OcpQpSolution, QpStatus};
use crate::real::Real;

/// Outcome of an NLP solve (acados' statuses).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NlpStatus {
    /// Converged to the KKT tolerance (or, for SQP-RTI, the iteration completed).
    Success,
    /// Stopped at the iteration limit.
    MaxIterations,
    /// The line search could not make progress.
    MinStep,
    /// The QP solver failed with this status.
    QpFailure(QpStatus),
    /// A NaN or infinite value appeared in the model evaluation or the iterates.
    NanDetected,
    /// The time budget ran out.
    Timeout,
    /// The measured state, the parameters or the problem data were not finite.
    InvalidInput,
}

impl NlpStatus {
    /// True when the solution may be applied: converged, or stopped early with a usable iterate.
    pub fn is_usable(self) -> bool {
        matches!(
            self,
            NlpStatus::Success | NlpStatus::MaxIterations | NlpStatus::Timeout | NlpStatus::MinStep
        )
    }
}

/// A monotonic clock the platform provides (std clock on the host, a hardware timer on a board),
/// or a clock that counts modelled work instead of time ([`ModelledClock`]).
pub trait Clock {
    /// Microseconds since an arbitrary, fixed origin.
    fn micros(&self) -> u64;

    /// Charges `us` microseconds of modelled work (the solvers call it as they work): a clock
    /// that counts work advances by it, a real clock ignores it.
    fn charge(&self, _us: u64) {}
}

/// The modelled cost of each piece of solver work, microseconds: about twice the medians of
/// the host this project is measured on, for the pendulum's OCP (`NX = 4`, `N = 20`), so that a
/// modelled budget is rarely overrun on the wall clock (`bench --clock modelled` reports both).
/// A [`ModelledClock`] advances by them, so that time budgets give the same iterations, and
/// hence the same results, whatever the machine's load.
pub mod cost {
    /// Linearising the OCP and building its QP (the SQP-RTI preparation phase, condensing
    /// included; measured median 13 us).
    pub const LINEARIZATION_US: u64 = 25;
    /// Solving a prepared QP, besides its iterations.
    pub const QP_SOLVE_US: u64 = 6;
    /// One QP (active-set or interior-point) iteration.
    pub const QP_ITERATION_US: u64 = 2;
    /// Rolling out and evaluating a trial point (a line-search step, a DDP forward pass).
    pub const EVALUATION_US: u64 = 6;
    /// One DDP backward pass.
    pub const BACKWARD_PASS_US: u64 = 16;
}

/// A clock that never advances: no time budget.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoClock;

impl Clock for NoClock {
    fn micros(&self) -> u64 {
        0
    }
}

/// The std clock (host only).
#[cfg(feature = "std")]
#[derive(Clone, Copy, Debug)]
pub struct StdClock(std::time::Instant);

#[cfg(feature = "std")]
impl Default for StdClock {
    fn default() -> Self {
        Self(std::time::Instant::now())
    }
}

#[cfg(feature = "std")]
impl Clock for StdClock {
    fn micros(&self) -> u64 {
        self.0.elapsed().as_micros() as u64
    }
}

/// A clock that reads the work charged to it ([`cost`]), not time: deterministic budgets, for
/// benchmarks and scores that must not depend on the machine's load.
#[derive(Debug, Default)]
pub struct ModelledClock {
    spent: core::cell::Cell<u64>,
}

impl Clock for ModelledClock {
    fn micros(&self) -> u64 {
        self.spent.get()
    }

    fn charge(&self, us: u64) {
        self.spent.set(self.spent.get().saturating_add(us));
    }
}

/// The time budget of a solve (or of a whole control call): the clock reading by which it must
/// have returned. An iteration starts only if the time left exceeds the longest iteration so
/// far, so that the budget holds rather than being overrun by the iteration that crosses it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Deadline {
    was_cut: bool,
    start: u64,
    at: u64,
    last: u64,
    longest: u64,
    expected: u64,
}

impl Deadline {
    /// No budget.
    pub const NONE: Deadline = Deadline {
        was_cut: false,
        start: 0,
        at: u64::MAX,
        last: 0,
        longest: 0,
        expected: 0,
    };

    /// `budget_us` microseconds from now on `clock` (`0`: no budget).
    pub fn after<C: Clock>(clock: &C, budget_us: u64) -> Self {
        Self::since(clock, clock.micros(), budget_us)
    }

    /// `budget_us` microseconds from `start_us` on `clock` (a reading taken earlier: the
    /// start of the call; `0`: no budget).
    pub fn since<C: Clock>(clock: &C, start_us: u64, budget_us: u64) -> Self {
        if budget_us == 0 {
            return Self::NONE;
        }
        Deadline {
            was_cut: false,
            start: start_us,
            at: start_us.saturating_add(budget_us),
            last: clock.micros(),
            longest: 0,
            expected: 0,
        }
    }

    /// Whether one more iteration fits; call it once per iteration, before the iteration's work
    /// (the time since the previous call is taken as an iteration's cost).
    pub fn allows<C: Clock>(&mut self, clock: &C) -> bool {
        if self.at == u64::MAX {
            return true;
        }
        let now = clock.micros();
        self.longest = self.longest.max(now.saturating_sub(self.last));
        self.last = now;
        now.saturating_add(self.forecast()) < self.at
    }

    /// Whether the budget is spent, or an iteration was [`cut`](Self::cut) short by it.
    pub fn passed<C: Clock>(&self, clock: &C) -> bool {
        self.at != u64::MAX && (self.was_cut || clock.micros() >= self.at)
    }

    /// Whether `cost_us` more of work ends before the deadline.
    pub fn fits<C: Clock>(&self, clock: &C, cost_us: u64) -> bool {
        self.at == u64::MAX || clock.micros().saturating_add(cost_us) < self.at
    }

    /// Takes `iteration_us` (what an iteration cost on earlier calls) as the cost of an
    /// iteration from the start, so that the first [`allows`](Self::allows) of a call already
    /// knows it.
    pub fn expect(&mut self, iteration_us: u64) {
        self.expected = iteration_us;
    }

    /// The same deadline, `reserve_us` earlier, for a loop nested inside one step of this one
    /// (a QP's iterations inside an SQP iteration or an RTI feedback), starting now: it learns
    /// the length of its own iterations and leaves this one's forecast alone.
    pub fn nested<C: Clock>(&self, clock: &C, reserve_us: u64) -> Deadline {
        if self.at == u64::MAX {
            return Self::NONE;
        }
        Deadline {
            was_cut: false,
            start: self.start,
            at: self.at.saturating_sub(reserve_us).max(self.start),
            last: clock.micros(),
            longest: 0,
            expected: 0,
        }
    }

    /// Records an iteration cut short by the deadline (its QP stopped): it ran since the last
    /// [`allows`](Self::allows) and needed more, taken as the longest iteration so far once more,
    /// so that the forecast built from [`longest`](Self::longest) starts no such iteration in a
    /// later call where it would not fit; and nothing more of this kind starts in this call
    /// ([`passed`](Self::passed)).
    pub fn cut<C: Clock>(&mut self, clock: &C) {
        if self.at != u64::MAX {
            let now = clock.micros();
            self.longest = self.longest.saturating_add(now.saturating_sub(self.last));
            self.last = now;
            self.was_cut = true;
        }
    }

    /// The forecast of one more iteration that [`allows`](Self::allows) reserves: the longest
    /// so far or the expected one, us.
    pub fn forecast(&self) -> u64 {
        self.longest.max(self.expected)
    }

    /// The longest iteration measured so far (`0`: none), us.
    pub fn longest(&self) -> u64 {
        self.longest
    }
}

/// The runtime data of the NLP: grid, references, weights and bounds (and the bounds of `NC`
/// path constraints per stage, none by default).
#[derive(Clone, Debug)]
pub struct OcpDefinition<T, const NX: usize, const NU: usize, const N: usize, const NC: usize = 0> {
    /// Shooting-interval lengths `dt_k` (uniform or growing).
    pub interval: [T; N],
    /// State references `x_ref_k` of the stage costs, per node `0..N-1`.
    pub x_ref: [[T; NX]; N],
    /// State reference `x_ref_N` of the terminal cost.
    pub x_ref_n: [T; NX],
    /// Input references `u_ref_k` of the input cost, per stage.
    pub u_ref: [[T; NU]; N],
    /// The model's state cost term of the stages (one of its [`CostTerm`]s).
    pub stage_cost: CostTerm,
    /// The model's state cost term of the terminal node.
    pub terminal_cost: CostTerm,
    /// Stage state weights (diagonal of `Q`).
    pub q: [T; NX],
    /// Input weights (diagonal of `R`).
    pub r: [T; NU],
    /// Terminal state weights (diagonal of `Q_N`).
    pub q_terminal: [T; NX],
    /// A full terminal weight matrix `P`, symmetric positive semidefinite, whose
    /// `1/2 (x_N - x_ref_N)' P (x_N - x_ref_N)` is added to the terminal cost term (zero by
    /// default; the LQR cost-to-go at the target: [`crate::lqr`]).
    pub p_terminal: [[T; NX]; NX],
    /// Per-node cost scaling `s_k`.
    pub scaling: [T; N],
    /// Input lower bounds, per stage.
    pub lbu: [[T; NU]; N],
    /// Input upper bounds, per stage.
    pub ubu: [[T; NU]; N],
    /// State lower bounds of nodes `1..N-1` (entry 0 is ignored: `x_0` is the measurement).
    pub lbx: [[T; NX]; N],
    /// State upper bounds of nodes `1..N-1` (entry 0 is ignored).
    pub ubx: [[T; NX]; N],
    /// Terminal state lower bounds.
    pub lbx_n: [T; NX],
    /// Terminal state upper bounds.
    pub ubx_n: [T; NX],
    /// Which state bounds are soft.
    pub soft: [bool; NX],
    /// L1 penalty on soft-bound slacks.
    pub soft_linear: T,
    /// L2 penalty on soft-bound slacks.
    pub soft_quadratic: T,
    /// Lower bounds `lh_k` of the path constraints on stages `0..N-1` (`-inf`: none).
    pub lh: [[T; NC]; N],
    /// Upper bounds `uh_k` of the path constraints (`inf`: none).
    pub uh: [[T; NC]; N],
    /// Which path constraints are soft (penalised like the soft state bounds).
    pub soft_h: [bool; NC],
}

impl<T: Real, const NX: usize, const NU: usize, const N: usize, const NC: usize>
    OcpDefinition<T, NX, NU, N, NC>
{
    /// A uniform grid over `horizon` seconds, unit weights and no bounds.
    pub fn new(horizon: T) -> Self {
        let inf = T::INFINITY;
        Self {
            interval: [horizon / T::lit(N as f64); N],
            x_ref: [[T::ZERO; NX]; N],
            x_ref_n: [T::ZERO; NX],
            u_ref: [[T::ZERO; NU]; N],
            stage_cost: CostTerm::LINEAR,
            terminal_cost: CostTerm::LINEAR,
            q: [T::ONE; NX],
            r: [T::ONE; NU],
            q_terminal: [T::ONE; NX],
            p_terminal: [[T::ZERO; NX]; NX],
            scaling: [T::ONE; N],
            lbu: [[-inf; NU]; N],
            ubu: [[inf; NU]; N],
            lbx: [[-inf; NX]; N],
            ubx: [[inf; NX]; N],
            lbx_n: [-inf; NX],
            ubx_n: [inf; NX],
            soft: [false; NX],
            soft_linear: T::ZERO,
            soft_quadratic: T::ZERO,
            lh: [[-inf; NC]; N],
            uh: [[inf; NC]; N],
            soft_h: [false; NC],
        }
    }

    /// Sets the state reference of every node, the terminal one included.
    pub fn set_x_ref(&mut self, x_ref: &[T; NX]) {
        self.x_ref = [*x_ref; N];
        self.x_ref_n = *x_ref;
    }

    /// Sets the input bounds of every stage.
    pub fn set_input_bounds(&mut self, lbu: [T; NU], ubu: [T; NU]) {
        self.lbu = [lbu; N];
        self.ubu = [ubu; N];
    }

    /// Sets the state bounds of every node `1..N-1` and, when `terminal`, of `x_N` too.
    pub fn set_state_bounds(&mut self, lbx: [T; NX], ubx: [T; NX], terminal: bool) {
        self.lbx = [lbx; N];
        self.ubx = [ubx; N];
        if terminal {
            self.lbx_n = lbx;
            self.ubx_n = ubx;
        }
    }

    /// Sets the path constraints' bounds `lh <= h(x_k, u_k) <= uh` on every stage.
    pub fn set_path_bounds(&mut self, lh: [T; NC], uh: [T; NC]) {
        self.lh = [lh; N];
        self.uh = [uh; N];
    }

    /// The Gauss-Newton model of the terminal cost at `x_n`: the model's term
    /// [`terminal_cost`](Self::terminal_cost) with weights [`q_terminal`](Self::q_terminal),
    /// plus the full weight [`p_terminal`](Self::p_terminal).
    pub fn terminal_quadratic<M: OcpModel<T, NX, NU>>(
        &self,
        model: &M,
        x_n: &[T; NX],
    ) -> StateQuadratic<T, NX> {
        let mut term = model.state_cost(self.terminal_cost, x_n, &self.x_ref_n, &self.q_terminal);
        let mut e = [T::ZERO; NX];
        for i in 0..NX {
            e[i] = x_n[i] - self.x_ref_n[i];
        }
        for i in 0..NX {
            let mut pe = T::ZERO;
            for j in 0..NX {
                pe += self.p_terminal[i][j] * e[j];
                term.hess[i][j] += self.p_terminal[i][j];
            }
            term.grad[i] += pe;
            term.value += T::lit(0.5) * e[i] * pe;
        }
        term
    }

    /// True when the definition is valid and `x0` is finite: what every solve checks first.
    pub fn accepts(&self, x0: &[T; NX]) -> bool {
        x0.iter().all(|v| v.is_finite()) && self.is_valid()
    }

    /// True when every number is finite where it must be (bounds may be infinite) and the grid
    /// and weights are valid.
    pub fn is_valid(&self) -> bool {
        let finite_nonneg = |v: T| v.is_finite() && v >= T::ZERO;
        // Each test one rolled loop, out of line (`all_finite`, `all_finite_nonneg`,
        // `all_ordered`): every preparation checks the per-node data, and a copy unrolled for
        // each array took 5.7 KB of the Cortex-M4's flash.
        let from = 1.min(N);
        all_finite_nonneg(&self.interval, true)
            && all_finite(self.x_ref.as_flattened())
            && all_finite(&self.x_ref_n)
            && all_finite(self.u_ref.as_flattened())
            && all_finite_nonneg(&self.q, false)
            && all_finite_nonneg(&self.r, false)
            && all_finite_nonneg(&self.q_terminal, false)
            && all_finite(self.p_terminal.as_flattened())
            && crate::lqr::is_symmetric(&self.p_terminal)
            && (0..NX).all(|i| self.p_terminal[i][i] >= T::ZERO)
            && all_finite_nonneg(&self.scaling, false)
            && all_ordered(self.lbu.as_flattened(), self.ubu.as_flattened())
            && all_ordered(
                self.lbx[from..].as_flattened(),
                self.ubx[from..].as_flattened(),
            )
            && all_ordered(&self.lbx_n, &self.ubx_n)
            && all_ordered(self.lh.as_flattened(), self.uh.as_flattened())
            && finite_nonneg(self.soft_linear)
            && finite_nonneg(self.soft_quadratic)
    }
}

/// True when every entry is finite and non-negative (weights), or positive if `positive` (time
/// steps). Without short-circuiting; out of line like [`all_finite`]: one loop for every length
/// (a helper called once is specialised to its caller's length and unrolled).
/// (`0 <= v < inf`, or `0 < v < inf`: two comparisons, false for NaN; `is_finite` and the sign
/// tests took about 25 integer instructions per entry on the Cortex-M4F.)
#[inline(never)]
fn all_finite_nonneg<T: Real>(s: &[T], positive: bool) -> bool {
    let low = |v: T| if positive { v > T::ZERO } else { v >= T::ZERO };
    s.iter()
        .fold(true, |ok, &v| ok & low(v) & (v < T::INFINITY))
}

/// True when `lo[i] <= hi[i]` for every pair (bounds; infinite ones allowed, `<=` is false for
/// NaN). Without short-circuiting; out of line like [`all_finite`].
#[inline(never)]
fn all_ordered<T: Real>(lo: &[T], hi: &[T]) -> bool {
    lo.iter().zip(hi).fold(true, |ok, (l, h)| ok & (l <= h))
}

/// A primal iterate: states on every node and inputs on every interval.
#[derive(Clone, Copy, Debug)]
pub struct Trajectory<T, const NX: usize, const NU: usize, const N: usize> {
    /// States `x_0..x_{N-1}`.
    pub x: [[T; NX]; N],
    /// Terminal state `x_N`.
    pub x_n: [T; NX],
    /// Inputs `u_0..u_{N-1}`.
    pub u: [[T; NU]; N],
}

impl<T: Real, const NX: usize, const NU: usize, const N: usize> Trajectory<T, NX, NU, N> {
    /// Every node at `x`, every input zero.
    pub fn constant(x: &[T; NX]) -> Self {
        Self {
            x: [*x; N],
            x_n: *x,
            u: [[T::ZERO; NU]; N],
        }
    }

    /// The state on node `k = 0..=N`.
    #[inline]
    pub fn node(&self, k: usize) -> &[T; NX] {
        if k < N {
            &self.x[k]
        } else {
            &self.x_n
        }
    }

    /// Simulates the inputs forward from `x0`, making the states consistent with the dynamics.
    pub fn roll_out<M: OcpModel<T, NX, NU>>(&mut self, model: &M, x0: &[T; NX], interval: &[T; N]) {
        let mut x = *x0;
        for k in 0..N {
            self.x[k] = x;
            x = model.discrete(&x, &self.u[k], interval[k]);
        }
        self.x_n = x;
    }

    /// True when every entry is finite.
    pub fn is_finite(&self) -> bool {
        all_finite(self.x.as_flattened())
            && all_finite(&self.x_n)
            && all_finite(self.u.as_flattened())
    }

    /// Moves the trajectory `elapsed` seconds ahead on the grid `interval`: node `k` takes the
    /// value the old trajectory had at time `t_k + elapsed` (linear interpolation of states,
    /// inputs held piecewise constant); past the end, the last values are held.
    pub fn shift_time(&mut self, elapsed: T, interval: &[T; N]) {
        if !(elapsed > T::ZERO) {
            return;
        }
        // In place, without a copy of the old trajectory: node `k`'s new time is at least its
        // old one (`elapsed > 0`, and rounded sums are monotonic), so it reads old nodes
        // `seg, seg + 1 >= k` only, and no node `>= k` has been overwritten yet.
        let old = self;
        // Walk the old grid while computing the new node times.
        let mut t_new = elapsed;
        let mut seg = 0usize;
        let mut seg_start = T::ZERO;
        for k in 0..=N {
            while seg < N && t_new >= seg_start + interval[seg] {
                seg_start += interval[seg];
                seg += 1;
            }
            let (x, u) = if seg >= N {
                (old.x_n, old.u[N - 1])
            } else {
                let theta = ((t_new - seg_start) / interval[seg]).clamp(T::ZERO, T::ONE);
                let a = old.node(seg);
                let b = old.node(seg + 1);
                let mut x = [T::ZERO; NX];
                for i in 0..NX {
                    x[i] = a[i] + theta * (b[i] - a[i]);
                }
                (x, old.u[seg])
            };
            if k < N {
                old.x[k] = x;
                old.u[k] = u;
                t_new += interval[k];
            } else {
                old.x_n = x;
            }
        }
    }

    /// Drops the first interval and appends a zero input (the seed's fallback shift).
    pub fn shift_left_zero<M: OcpModel<T, NX, NU>>(&mut self, model: &M, interval: &[T; N]) {
        for k in 0..N - 1 {
            self.x[k] = self.x[k + 1];
            self.u[k] = self.u[k + 1];
        }
        self.x[N - 1] = self.x_n;
        self.u[N - 1] = [T::ZERO; NU];
        self.x_n = model.discrete(&self.x[N - 1], &self.u[N - 1], interval[N - 1]);
    }
}

/// Residuals of the first-order optimality conditions (acados' `res_stat`, `res_eq`,
/// `res_ineq`, `res_comp`), in the infinity norm.
#[derive(Clone, Copy, Debug, Default)]
pub struct KktResidual<T> {
    /// Stationarity of the Lagrangian.
    pub stationarity: T,
    /// Dynamics defects and the initial-state residual.
    pub equality: T,
    /// Bound violations (hard bounds).
    pub inequality: T,
    /// Complementarity of bound multipliers and distances to the bounds.
    pub complementarity: T,
}

impl<T: Real> KktResidual<T> {
    /// The largest of the four residuals.
    pub fn max(&self) -> T {
        self.stationarity
            .max(self.equality)
            .max(self.inequality)
            .max(self.complementarity)
    }
}

/// Statistics of the last solve.
#[derive(Clone, Copy, Debug, Default)]
pub struct SolveStats<T> {
    /// NLP iterations.
    pub iterations: u32,
    /// QP iterations summed over the NLP iterations.
    pub qp_iterations: u32,
    /// The KKT residual at the returned iterate (when computed).
    pub kkt: KktResidual<T>,
    /// The cost at the returned iterate.
    pub cost: T,
}

/// The stage cost of node `k` and its Gauss-Newton model, written into the QP's stage `k`
/// (`Q_k`, `q_k`, `R_k`, `r_k`); returns the cost value.
fn stage_quadratic<M, T, const NX: usize, const NU: usize, const N: usize, const NC: usize>(
    model: &M,
    def: &OcpDefinition<T, NX, NU, N, NC>,
    k: usize,
    x: &[T; NX],
    u: &[T; NU],
    qp: &mut OcpQp<T, NX, NU, N, NC>,
) -> T
where
    M: OcpModel<T, NX, NU>,
    T: Real,
{
    let scale = def.scaling[k];
    if let Some(st) = model.stage_term(def.stage_cost, x, u, &def.x_ref[k], &def.q) {
        for i in 0..NX {
            qp.q_vec[k][i] = scale * st.grad_x[i];
            for j in 0..NX {
                qp.q_mat[k][i][j] = scale * st.hess_xx[i][j];
            }
        }
        for i in 0..NU {
            qp.r_vec[k][i] = scale * st.grad_u[i];
            for j in 0..NU {
                qp.r_mat[k][i][j] = scale * st.hess_uu[i][j];
            }
            for j in 0..NX {
                qp.s_mat[k][i][j] = scale * st.hess_xu[j][i];
            }
        }
        return scale * st.value;
    }
    let sq = model.state_cost(def.stage_cost, x, &def.x_ref[k], &def.q);
    state_term_quadratic(def, k, u, &sq, qp)
}

/// The state term `sq` of node `k` plus `1/2 (u - u_ref)' diag(r) (u - u_ref)`, written into
/// the QP's stage `k` (`Q_k`, `q_k`, `R_k`, `r_k`, `S_k = 0`); returns the cost value.
fn state_term_quadratic<T, const NX: usize, const NU: usize, const N: usize, const NC: usize>(
    def: &OcpDefinition<T, NX, NU, N, NC>,
    k: usize,
    u: &[T; NU],
    sq: &StateQuadratic<T, NX>,
    qp: &mut OcpQp<T, NX, NU, N, NC>,
) -> T
where
    T: Real,
{
    let scale = def.scaling[k];
    let mut value = sq.value;
    for i in 0..NX {
        qp.q_vec[k][i] = scale * sq.grad[i];
        for j in 0..NX {
            qp.q_mat[k][i][j] = scale * sq.hess[i][j];
        }
    }
    for i in 0..NU {
        let du = u[i] - def.u_ref[k][i];
        value += T::lit(0.5) * def.r[i] * du * du;
        qp.r_vec[k][i] = scale * def.r[i] * du;
        for j in 0..NU {
            qp.r_mat[k][i][j] = if i == j { scale * def.r[i] } else { T::ZERO };
        }
        qp.s_mat[k][i] = [T::ZERO; NX];
    }
    scale * value
}

/// The value of the (scaled) stage cost of node `k`: the model's stage term in `(x, u)` if
/// `def.stage_cost` is one, else the state term plus `1/2 (u - u_ref)' diag(r) (u - u_ref)`.
pub(crate) fn stage_value<M, T, const NX: usize, const NU: usize, const N: usize, const NC: usize>(
    model: &M,
    def: &OcpDefinition<T, NX, NU, N, NC>,
    k: usize,
    x: &[T; NX],
    u: &[T; NU],
) -> T
where
    M: OcpModel<T, NX, NU>,
    T: Real,
{
    if let Some(st) = model.stage_term(def.stage_cost, x, u, &def.x_ref[k], &def.q) {
        return def.scaling[k] * st.value;
    }
    let mut value = model
        .state_cost(def.stage_cost, x, &def.x_ref[k], &def.q)
        .value;
    for i in 0..NU {
        let du = u[i] - def.u_ref[k][i];
        value += T::lit(0.5) * def.r[i] * du * du;
    }
    def.scaling[k] * value
}

/// Builds the QP of one SQP iteration at the iterate `w` in delta form (variables are steps),
/// with Levenberg-Marquardt regularisation `levenberg` added to the Hessians. The initial-state
/// step `qp.x0` is left for the caller. Returns the cost at `w`, or `None` on a non-finite value
/// (or when the model has no `NC` path constraints: see [`has_path_constraints`]).
pub fn linearize<M, T, const NX: usize, const NU: usize, const N: usize, const NC: usize>(
    model: &M,
    def: &OcpDefinition<T, NX, NU, N, NC>,
    w: &Trajectory<T, NX, NU, N>,
    levenberg: T,
    qp: &mut OcpQp<T, NX, NU, N, NC>,
) -> Option<T>
where
    M: OcpModel<T, NX, NU>,
    T: Real,
{
    let cost = linearize_unchecked(model, def, w, levenberg, qp)?;
    // (`all_finite`: one product and sum per entry, one test per array.)
    let finite = all_finite(qp.a.as_flattened().as_flattened())
        && all_finite(qp.b.as_flattened().as_flattened())
        && all_finite(qp.c.as_flattened())
        && all_finite(qp.c_mat.as_flattened().as_flattened())
        && all_finite(qp.d_mat.as_flattened().as_flattened());
    finite.then_some(cost)
}

/// [`linearize`] without its test of the dynamics and path-constraint data (`a`, `b`, `c`,
/// `c_mat`, `d_mat`): `None` only for a non-finite cost (or a model without the path
/// constraints). For the RTI preparation, whose QP solver's `prepare` tests every entry of the
/// QP ([`QpStatus::NonFiniteData`](crate::qp::QpStatus::NonFiniteData)) right after: the same
/// test twice took 1 900 of the Cortex-M4F's instructions per preparation.
pub(crate) fn linearize_unchecked<
    M,
    T,
    const NX: usize,
    const NU: usize,
    const N: usize,
    const NC: usize,
>(
    model: &M,
    def: &OcpDefinition<T, NX, NU, N, NC>,
    w: &Trajectory<T, NX, NU, N>,
    levenberg: T,
    qp: &mut OcpQp<T, NX, NU, N, NC>,
) -> Option<T>
where
    M: OcpModel<T, NX, NU>,
    T: Real,
{
    let mut cost = T::ZERO;
    for k in 0..N {
        let (x, u, dt) = (&w.x[k], &w.u[k], def.interval[k]);
        // The model's node linearisation in one call where it has one for this term.
        let fused = if M::FUSED_STATE_COSTS {
            model.sensitivity_and_state_cost(def.stage_cost, x, u, dt, &def.x_ref[k], &def.q)
        } else {
            None
        };
        let (sens, state_term) = match fused {
            Some((sens, sq)) => (sens, Some(sq)),
            None => (model.discrete_sensitivity(x, u, dt), None),
        };
        let next = w.node(k + 1);
        qp.a[k] = sens.a;
        qp.b[k] = sens.b;
        for i in 0..NX {
            qp.c[k][i] = sens.x_next[i] - next[i];
        }
        cost += match state_term {
            Some(sq) => state_term_quadratic(def, k, u, &sq, qp),
            None => stage_quadratic(model, def, k, x, u, qp),
        };
        for i in 0..NX {
            qp.q_mat[k][i][i] += levenberg;
        }
        for i in 0..NU {
            qp.r_mat[k][i][i] += levenberg;
            qp.lbu[k][i] = def.lbu[k][i] - w.u[k][i];
            qp.ubu[k][i] = def.ubu[k][i] - w.u[k][i];
        }
        for i in 0..NX {
            qp.lbx[k][i] = def.lbx[k][i] - w.x[k][i];
            qp.ubx[k][i] = def.ubx[k][i] - w.x[k][i];
        }
        if NC > 0 {
            let pc = model.path_constraint::<NC>(&w.x[k], &w.u[k])?;
            if !pc.h.iter().all(|v| v.is_finite()) {
                return None;
            }
            qp.c_mat[k] = pc.dh_dx;
            qp.d_mat[k] = pc.dh_du;
            for r in 0..NC {
                qp.lg[k][r] = def.lh[k][r] - pc.h[r];
                qp.ug[k][r] = def.uh[k][r] - pc.h[r];
            }
        }
    }
    let term = def.terminal_quadratic(model, &w.x_n);
    cost += term.value;
    qp.q_mat_n = term.hess;
    qp.q_vec_n = term.grad;
    for i in 0..NX {
        qp.q_mat_n[i][i] += levenberg;
        qp.lbx_n[i] = def.lbx_n[i] - w.x_n[i];
        qp.ubx_n[i] = def.ubx_n[i] - w.x_n[i];
    }
    qp.soft = def.soft;
    qp.soft_g = def.soft_h;
    qp.soft_linear = def.soft_linear;
    qp.soft_quadratic = def.soft_quadratic;
    cost.is_finite().then_some(cost)
}

/// Whether `model` has the `NC` path constraints an `OcpDefinition<.., NC>` asks for (always
/// true for `NC = 0`); the solvers return `NlpStatus::InvalidInput` otherwise.
pub fn has_path_constraints<M, T, const NX: usize, const NU: usize, const NC: usize>(
    model: &M,
    x: &[T; NX],
) -> bool
where
    M: OcpModel<T, NX, NU>,
    T: Real,
{
    NC == 0 || model.path_constraint::<NC>(x, &[T::ZERO; NU]).is_some()
}

/// Whether `model` has the stage and terminal cost terms `def` selects: a state or stage term
/// for the stages, a state term for the terminal node ([`OcpModel::cost_terms`],
/// [`OcpModel::stage_terms`]); the solvers return `NlpStatus::InvalidInput` otherwise.
pub fn has_cost_terms<M, T, const NX: usize, const NU: usize, const N: usize, const NC: usize>(
    model: &M,
    def: &OcpDefinition<T, NX, NU, N, NC>,
) -> bool
where
    M: OcpModel<T, NX, NU>,
    T: Real,
{
    let terms = model.cost_terms();
    def.stage_cost.index() < terms + model.stage_terms() && def.terminal_cost.index() < terms
}

/// Cost and constraint violation of an iterate: what the merit function needs.
#[derive(Clone, Copy, Debug)]
pub struct Evaluation<T> {
    /// Objective value.
    pub cost: T,
    /// L1 norm of the dynamics defects and initial-state residual, plus hard-bound and hard
    /// path-constraint violations.
    pub violation: T,
    /// Soft-bound penalty (L1 + L2 on the violations of soft bounds and path constraints; a
    /// model without the path constraints asked for gives NaN).
    pub soft_penalty: T,
}

/// How far `v` lies outside `[lb, ub]` (zero inside).
fn violation_of<T: Real>(v: T, lb: T, ub: T) -> T {
    (lb - v).max(v - ub).max(T::ZERO)
}

fn bound_violation<T: Real, const NX: usize>(
    x: &[T; NX],
    lb: &[T; NX],
    ub: &[T; NX],
    soft: &[bool; NX],
    soft_linear: T,
    soft_quadratic: T,
) -> (T, T) {
    let mut hard = T::ZERO;
    let mut penalty = T::ZERO;
    for i in 0..NX {
        let v = violation_of(x[i], lb[i], ub[i]);
        if soft[i] {
            penalty += soft_linear * v + T::lit(0.5) * soft_quadratic * v * v;
        } else {
            hard += v;
        }
    }
    (hard, penalty)
}

/// Evaluates cost, defects and bound violations of `w` for initial state `x0`.
pub fn evaluate<M, T, const NX: usize, const NU: usize, const N: usize, const NC: usize>(
    model: &M,
    def: &OcpDefinition<T, NX, NU, N, NC>,
    w: &Trajectory<T, NX, NU, N>,
    x0: &[T; NX],
) -> Evaluation<T>
where
    M: OcpModel<T, NX, NU>,
    T: Real,
{
    let mut cost = T::ZERO;
    let mut violation = T::ZERO;
    let mut soft_penalty = T::ZERO;
    for i in 0..NX {
        violation += (w.x[0][i] - x0[i]).abs();
    }
    for k in 0..N {
        cost += stage_value(model, def, k, &w.x[k], &w.u[k]);
        let next = model.discrete(&w.x[k], &w.u[k], def.interval[k]);
        let target = w.node(k + 1);
        for i in 0..NX {
            violation += (next[i] - target[i]).abs();
        }
        for i in 0..NU {
            violation += violation_of(w.u[k][i], def.lbu[k][i], def.ubu[k][i]);
        }
        if k > 0 {
            let (h, p) = bound_violation(
                &w.x[k],
                &def.lbx[k],
                &def.ubx[k],
                &def.soft,
                def.soft_linear,
                def.soft_quadratic,
            );
            violation += h;
            soft_penalty += p;
        }
        if NC > 0 {
            let (h, p) = match model.path_constraint::<NC>(&w.x[k], &w.u[k]) {
                Some(pc) => bound_violation(
                    &pc.h,
                    &def.lh[k],
                    &def.uh[k],
                    &def.soft_h,
                    def.soft_linear,
                    def.soft_quadratic,
                ),
                None => (T::ZERO, T::lit(f64::NAN)),
            };
            violation += h;
            soft_penalty += p;
        }
    }
    let (h, p) = bound_violation(
        &w.x_n,
        &def.lbx_n,
        &def.ubx_n,
        &def.soft,
        def.soft_linear,
        def.soft_quadratic,
    );
    violation += h;
    soft_penalty += p;
    cost += def.terminal_quadratic(model, &w.x_n).value;
    Evaluation {
        cost,
        violation,
        soft_penalty,
    }
}

/// The residuals of one bounded value `v` in `(lb, ub)` with its signed multiplier `l`
/// (positive on the upper side) into `res` (see [`kkt_residual`]); a soft row's with its
/// penalty `soft = Some((soft_linear, soft_quadratic))`. Out of line (see `max_abs`).
#[inline(never)]
fn bound_residual<T: Real>(
    res: &mut KktResidual<T>,
    v: T,
    (lb, ub): (T, T),
    l: T,
    soft: Option<(T, T)>,
) {
    let slack = if let Some((soft_linear, soft_quadratic)) = soft {
        let s = violation_of(v, lb, ub);
        let slope = soft_linear + soft_quadratic * s;
        res.complementarity = res
            .complementarity
            .max(l.abs() - slope)
            .max((s * (slope - l.abs())).abs());
        s
    } else {
        res.inequality = res.inequality.max(lb - v).max(v - ub);
        T::ZERO
    };
    let distance = if l > T::ZERO { ub - v } else { v - lb };
    let gap = distance + slack;
    if l != T::ZERO && gap.is_finite() {
        res.complementarity = res.complementarity.max((l * gap).abs());
    }
}

/// The KKT residual of iterate `w` with multipliers `lam`, from the QP data of a linearisation
/// at `w` made with zero regularisation (`qp.q_vec`, `qp.r_vec` are then the exact gradients).
pub fn kkt_residual<T, const NX: usize, const NU: usize, const N: usize, const NC: usize>(
    qp: &OcpQp<T, NX, NU, N, NC>,
    def: &OcpDefinition<T, NX, NU, N, NC>,
    w: &Trajectory<T, NX, NU, N>,
    x0: &[T; NX],
    lam: &OcpQpSolution<T, NX, NU, N, NC>,
) -> KktResidual<T>
where
    T: Real,
{
    let mut res = KktResidual {
        stationarity: T::ZERO,
        equality: T::ZERO,
        inequality: T::ZERO,
        complementarity: T::ZERO,
    };
    // Complementarity of a signed multiplier (positive on the upper side) with its bound
    // distance, and the violation. A soft row's slack `s >= 0` (its violation) moves the bound
    // by `s` and adds the slack's own conditions: `|l| <= soft_linear + soft_quadratic s` and
    // complementarity `s (soft_linear + soft_quadratic s - |l|) = 0`, so a row violated at the
    // optimum leaves no residual, nor does one at its bound with a tiny violation of rounding.
    let penalty = (def.soft_linear, def.soft_quadratic);
    let bound = |res: &mut KktResidual<T>, v: T, lb: T, ub: T, l: T, soft: bool| {
        bound_residual(res, v, (lb, ub), l, soft.then_some(penalty));
    };
    for i in 0..NX {
        res.equality = res.equality.max((w.x[0][i] - x0[i]).abs());
    }
    for k in 0..N {
        for i in 0..NX {
            res.equality = res.equality.max(qp.c[k][i].abs());
        }
        for r in 0..NC {
            // Delta form: the row's value at `w` is zero, its bounds `lh - h`, `uh - h`.
            bound(
                &mut res,
                T::ZERO,
                qp.lg[k][r],
                qp.ug[k][r],
                lam.lam_g[k][r],
                def.soft_h[r],
            );
        }
        for j in 0..NU {
            let mut g = qp.r_vec[k][j] + lam.lam_u[k][j];
            for i in 0..NX {
                g += qp.b[k][i][j] * lam.pi[k][i];
            }
            for r in 0..NC {
                g += qp.d_mat[k][r][j] * lam.lam_g[k][r];
            }
            res.stationarity = res.stationarity.max(g.abs());
            bound(
                &mut res,
                w.u[k][j],
                def.lbu[k][j],
                def.ubu[k][j],
                lam.lam_u[k][j],
                false,
            );
        }
        if k > 0 {
            for j in 0..NX {
                let mut g = qp.q_vec[k][j] - lam.pi[k - 1][j] + lam.lam_x[k][j];
                for i in 0..NX {
                    g += qp.a[k][i][j] * lam.pi[k][i];
                }
                for r in 0..NC {
                    g += qp.c_mat[k][r][j] * lam.lam_g[k][r];
                }
                res.stationarity = res.stationarity.max(g.abs());
                bound(
                    &mut res,
                    w.x[k][j],
                    def.lbx[k][j],
                    def.ubx[k][j],
                    lam.lam_x[k][j],
                    def.soft[j],
                );
            }
        }
    }
    for j in 0..NX {
        let g = qp.q_vec_n[j] - lam.pi[N - 1][j] + lam.lam_x_n[j];
        res.stationarity = res.stationarity.max(g.abs());
        bound(
            &mut res,
            w.x_n[j],
            def.lbx_n[j],
            def.ubx_n[j],
            lam.lam_x_n[j],
            def.soft[j],
        );
    }
    res
}

/// The largest multiplier magnitude: the penalty the L1 merit function needs.
pub(crate) fn max_multiplier<
    T: Real,
    const NX: usize,
    const NU: usize,
    const N: usize,
    const NC: usize,
>(
    lam: &OcpQpSolution<T, NX, NU, N, NC>,
) -> T {
    let m = max_abs(T::ZERO, lam.pi.as_flattened());
    let m = max_abs(m, lam.lam_u.as_flattened());
    let m = max_abs(m, lam.lam_x.as_flattened());
    let m = max_abs(m, &lam.lam_x_n);
    max_abs(m, lam.lam_g.as_flattened())
}

// The SQP iteration's loops over the horizon (`max_multiplier`, `apply_step`,
// `blend_multipliers`, the bounds of `kkt_residual`) run through these out-of-line helpers,
// one rolled loop each, as `all_finite` does: unrolled at every caller they took 3.4 KB of the
// Cortex-M4's flash for code that only the full SQP (a warm start's) runs. The same operations
// on every entry, in the same order.

/// `m` and the magnitudes of `s`: their largest.
#[inline(never)]
fn max_abs<T: Real>(m: T, s: &[T]) -> T {
    s.iter().fold(m, |m, v| m.max(v.abs()))
}

/// `out = w + alpha * step`, entry by entry.
#[inline(never)]
fn step_into<T: Real>(out: &mut [T], w: &[T], alpha: T, step: &[T]) {
    for ((o, w), s) in out.iter_mut().zip(w).zip(step) {
        *o = *w + alpha * *s;
    }
}

/// `a += alpha (b - a)`, entry by entry.
#[inline(never)]
fn blend_into<T: Real>(a: &mut [T], b: &[T], alpha: T) {
    for (a, b) in a.iter_mut().zip(b) {
        *a += alpha * (*b - *a);
    }
}

/// `w + alpha * step`, with the QP's primal step.
pub(crate) fn apply_step<
    T: Real,
    const NX: usize,
    const NU: usize,
    const N: usize,
    const NC: usize,
>(
    w: &Trajectory<T, NX, NU, N>,
    step: &OcpQpSolution<T, NX, NU, N, NC>,
    alpha: T,
    out: &mut Trajectory<T, NX, NU, N>,
) {
    step_into(
        out.x.as_flattened_mut(),
        w.x.as_flattened(),
        alpha,
        step.x.as_flattened(),
    );
    step_into(
        out.u.as_flattened_mut(),
        w.u.as_flattened(),
        alpha,
        step.u.as_flattened(),
    );
    step_into(&mut out.x_n, &w.x_n, alpha, &step.x_n);
}

/// Whether the full step `w + step` is finite in every entry (without storing it).
pub(crate) fn step_is_finite<
    T: Real,
    const NX: usize,
    const NU: usize,
    const N: usize,
    const NC: usize,
>(
    w: &Trajectory<T, NX, NU, N>,
    step: &OcpQpSolution<T, NX, NU, N, NC>,
) -> bool {
    sums_finite(w.x.as_flattened(), step.x.as_flattened())
        && sums_finite(w.u.as_flattened(), step.u.as_flattened())
        && sums_finite(&w.x_n, &step.x_n)
}

/// The full step in place: `w += step` (the same sums as [`apply_step`] with `alpha = 1`).
pub(crate) fn add_step<
    T: Real,
    const NX: usize,
    const NU: usize,
    const N: usize,
    const NC: usize,
>(
    w: &mut Trajectory<T, NX, NU, N>,
    step: &OcpQpSolution<T, NX, NU, N, NC>,
) {
    add_to(w.x.as_flattened_mut(), step.x.as_flattened());
    add_to(w.u.as_flattened_mut(), step.u.as_flattened());
    add_to(&mut w.x_n, &step.x_n);
}

/// Multipliers `lam + alpha (qp - lam)`.
pub(crate) fn blend_multipliers<
    T: Real,
    const NX: usize,
    const NU: usize,
    const N: usize,
    const NC: usize,
>(
    lam: &mut OcpQpSolution<T, NX, NU, N, NC>,
    qp: &OcpQpSolution<T, NX, NU, N, NC>,
    alpha: T,
) {
    blend_into(lam.pi.as_flattened_mut(), qp.pi.as_flattened(), alpha);
    blend_into(lam.lam_x.as_flattened_mut(), qp.lam_x.as_flattened(), alpha);
    blend_into(lam.lam_u.as_flattened_mut(), qp.lam_u.as_flattened(), alpha);
    blend_into(lam.lam_g.as_flattened_mut(), qp.lam_g.as_flattened(), alpha);
    blend_into(&mut lam.lam_x_n, &qp.lam_x_n, alpha);
}

/// Directional derivative of the cost plus the soft penalty along the QP step (from the QP's
/// gradients and its bounds in delta form, so at the linearisation point): the slope that the
/// line search's Armijo test compares with.
pub(crate) fn cost_slope<
    T: Real,
    const NX: usize,
    const NU: usize,
    const N: usize,
    const NC: usize,
>(
    qp: &OcpQp<T, NX, NU, N, NC>,
    step: &OcpQpSolution<T, NX, NU, N, NC>,
) -> T {
    let mut d = T::ZERO;
    for k in 0..N {
        for i in 0..NX {
            d += qp.q_vec[k][i] * step.x[k][i];
        }
        for i in 0..NU {
            d += qp.r_vec[k][i] * step.u[k][i];
        }
    }
    for i in 0..NX {
        d += qp.q_vec_n[i] * step.x_n[i];
    }
    let soft = |lower: T, upper: T, dv: T| {
        soft_penalty_slope(qp.soft_linear, qp.soft_quadratic, lower, upper, dv)
    };
    for k in 1..N {
        for i in (0..NX).filter(|&i| qp.soft[i]) {
            d += soft(qp.lbx[k][i], qp.ubx[k][i], step.x[k][i]);
        }
    }
    for i in (0..NX).filter(|&i| qp.soft[i]) {
        d += soft(qp.lbx_n[i], qp.ubx_n[i], step.x_n[i]);
    }
    for k in 0..N {
        for r in (0..NC).filter(|&r| qp.soft_g[r]) {
            let mut dv = T::ZERO;
            for i in 0..NX {
                dv += qp.c_mat[k][r][i] * step.x[k][i];
            }
            for j in 0..NU {
                dv += qp.d_mat[k][r][j] * step.u[k][j];
            }
            d += soft(qp.lg[k][r], qp.ug[k][r], dv);
        }
    }
    d
}

/// One-sided directional derivative of a soft row's penalty `linear v + quadratic v^2 / 2`, `v`
/// its violation, for a change `dv` of the row; `lower` and `upper` are the bounds minus the
/// row's value (delta form).
fn soft_penalty_slope<T: Real>(linear: T, quadratic: T, lower: T, upper: T, dv: T) -> T {
    if upper < T::ZERO {
        (linear - quadratic * upper) * dv
    } else if lower > T::ZERO {
        -(linear + quadratic * lower) * dv
    } else if upper == T::ZERO {
        linear * dv.max(T::ZERO)
    } else if lower == T::ZERO {
        linear * (-dv).max(T::ZERO)
    } else {
        T::ZERO
    }
}

#[cfg(test)]
pub(crate) mod test_models;
