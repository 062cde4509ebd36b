// The emitted code before issue 11 (main at 06cd504, the pendulum hard-wired in mpc-codegen),
// kept verbatim so that `cargo bench -p generated` times it side by side with today's.
use mpc_runtime::{OcpModel, Real, Sensitivity, StateCost, StateQuadratic};
/// Number of states `(q1, q2, dq1, dq2)`.
pub const NX: usize = 4;
/// Number of inputs (acrobot: only the elbow is driven, `B u = (0, u)`).
pub const NU: usize = 1;
/// Number of parameters `p = [m1, m2, l1, l2, r1, r2, I1, I2, b1, b2, cf1, cf2, Ir, gr, g]`.
pub const NP: usize = 15;
/// RK4 substeps per shooting interval in [`rk4`] and [`rk4_sensitivity`].
pub const RK4_SUBSTEPS: usize = 1;
/// Operation counts of [`dynamics`].
pub const DYNAMICS_OPS: crate::OpCount = crate::OpCount {
    adds: 22,
    muls: 40,
    divs: 1,
    negs: 0,
    trig: 4,
    sqrt: 0,
    powi: 0,
};
/// Operation counts of [`dynamics_jacobian`].
pub const DYNAMICS_JACOBIAN_OPS: crate::OpCount = crate::OpCount {
    adds: 48,
    muls: 95,
    divs: 3,
    negs: 2,
    trig: 4,
    sqrt: 0,
    powi: 0,
};
/// Operation counts of [`mass_matrix`].
pub const MASS_MATRIX_OPS: crate::OpCount = crate::OpCount {
    adds: 8,
    muls: 9,
    divs: 0,
    negs: 0,
    trig: 1,
    sqrt: 0,
    powi: 0,
};
/// Operation counts of [`rk4`].
pub const RK4_OPS: crate::OpCount = crate::OpCount {
    adds: 107,
    muls: 152,
    divs: 4,
    negs: 0,
    trig: 16,
    sqrt: 0,
    powi: 0,
};
/// Operation counts of [`rk4_sensitivity`].
pub const RK4_SENSITIVITY_OPS: crate::OpCount = crate::OpCount {
    adds: 498,
    muls: 844,
    divs: 12,
    negs: 0,
    trig: 16,
    sqrt: 0,
    powi: 0,
};
/// Operation counts of [`energy`].
pub const ENERGY_OPS: crate::OpCount = crate::OpCount {
    adds: 14,
    muls: 26,
    divs: 0,
    negs: 0,
    trig: 2,
    sqrt: 0,
    powi: 0,
};
/// Operation counts of [`end_effector`].
pub const END_EFFECTOR_OPS: crate::OpCount = crate::OpCount {
    adds: 4,
    muls: 8,
    divs: 0,
    negs: 1,
    trig: 2,
    sqrt: 0,
    powi: 0,
};
/// Operation counts of [`state_cost_linear`].
pub const STATE_COST_LINEAR_OPS: crate::OpCount = crate::OpCount {
    adds: 7,
    muls: 9,
    divs: 0,
    negs: 0,
    trig: 0,
    sqrt: 0,
    powi: 0,
};
/// Operation counts of [`state_cost_embedding`].
pub const STATE_COST_EMBEDDING_OPS: crate::OpCount = crate::OpCount {
    adds: 15,
    muls: 25,
    divs: 0,
    negs: 0,
    trig: 4,
    sqrt: 0,
    powi: 0,
};
/// Operation counts of [`state_cost_energy`].
pub const STATE_COST_ENERGY_OPS: crate::OpCount = crate::OpCount {
    adds: 34,
    muls: 84,
    divs: 0,
    negs: 0,
    trig: 4,
    sqrt: 0,
    powi: 0,
};
/// The operation counts of every emitted function, by name.
pub const OP_COUNTS: [(&str, crate::OpCount); 10] = [
    ("dynamics", DYNAMICS_OPS),
    ("dynamics_jacobian", DYNAMICS_JACOBIAN_OPS),
    ("mass_matrix", MASS_MATRIX_OPS),
    ("rk4", RK4_OPS),
    ("rk4_sensitivity", RK4_SENSITIVITY_OPS),
    ("energy", ENERGY_OPS),
    ("end_effector", END_EFFECTOR_OPS),
    ("state_cost_linear", STATE_COST_LINEAR_OPS),
    ("state_cost_embedding", STATE_COST_EMBEDDING_OPS),
    ("state_cost_energy", STATE_COST_ENERGY_OPS),
];
/// The continuous dynamics `x_dot = f(x, u, p)`.
#[inline]
#[must_use]
pub fn dynamics<T: Real>(x: &[T; 4], u: &[T; 1], p: &[T; 15]) -> [T; 4] {
    let (t0, t1) = x[1].sin_cos();
    let t2 = p[1] * (p[2] * p[5]);
    let t3 = t1 * t2;
    let t4 = p[12] * (p[13] * p[13]);
    let t5 = p[12] + (t4 + (t3 * T::lit(2.0) + (p[1] * (p[2] * p[2]) + (p[6] + p[7]))));
    let t6 = p[7] + t3 - p[12] * p[13];
    let t7 = p[7] + t4;
    let (t8, t9) = x[0].sin_cos();
    let t10 = t2 * t0;
    let t11 = p[5] * (t1 * t8 + t0 * t9);
    let t12 = p[1] * p[14];
    let t13 = t10 * (T::lit(2.0) * (x[2] * x[3]) + x[3] * x[3])
        - (t8 * (p[14] * (p[0] * p[4])) + (p[2] * t8 + t11) * t12)
        - (x[2] * p[8] + p[10] * (x[2] * T::lit(100.0)).atan());
    let t14 = u[0] - t10 * (x[2] * x[2]) - t11 * t12
        - (x[3] * p[9] + p[11] * (x[3] * T::lit(100.0)).atan());
    let t15 = T::ONE / (t5 * t7 - t6 * t6);
    [x[2], x[3], t15 * (t7 * t13 - t6 * t14), t15 * (t5 * t14 - t6 * t13)]
}
/// The linearisation of the continuous dynamics: `(d f / d x, d f / d u)`.
#[inline]
#[must_use]
pub fn dynamics_jacobian<T: Real>(
    x: &[T; 4],
    u: &[T; 1],
    p: &[T; 15],
) -> ([[T; 4]; 4], [[T; 1]; 4]) {
    let (t0, t1) = x[1].sin_cos();
    let t2 = p[1] * (p[2] * p[5]);
    let t3 = t1 * t2;
    let t4 = p[12] * (p[13] * p[13]);
    let t5 = p[12] + (t4 + (t3 * T::lit(2.0) + (p[1] * (p[2] * p[2]) + (p[6] + p[7]))));
    let t6 = p[12] * p[13];
    let t7 = p[7] + t3;
    let t8 = t7 - t6;
    let t9 = p[7] + t4;
    let (t10, t11) = x[0].sin_cos();
    let t12 = t2 * t0;
    let t13 = T::lit(2.0) * (x[2] * x[3]) + x[3] * x[3];
    let t14 = x[2] * x[2];
    let t15 = p[14] * (p[0] * p[4]);
    let t16 = p[5] * (t1 * t10 + t0 * t11);
    let t17 = p[1] * p[14];
    let t18 = x[2] * T::lit(100.0);
    let t19 = x[3] * T::lit(100.0);
    let t20 = t12 * t13 - (t10 * t15 + (p[2] * t10 + t16) * t17)
        - (x[2] * p[8] + p[10] * t18.atan());
    let t21 = u[0] - t12 * t14 - t16 * t17 - (x[3] * p[9] + p[11] * t19.atan());
    let t22 = T::ONE / (t5 * t9 - t8 * t8);
    let t23 = p[5] * (t1 * t11 - t10 * t0);
    let t24 = t11 * t15 + t17 * (p[2] * t11 + t23);
    let t25 = t17 * t23;
    let t26 = T::lit(2.0) * t12;
    let t27 = t3 * t13 - t25;
    let t28 = t25 + t3 * t14;
    let t29 = (t12 * (T::lit(2.0) * t8) - t9 * t26) * (t22 * t22);
    let t30 = x[3] * T::lit(2.0);
    let t31 = x[2] * T::lit(2.0);
    let t32 = t12 * t31;
    let t33 = t12 * t30
        - (p[8] + p[10] * (T::lit(100.0) * (T::ONE / (T::ONE + t18 * t18))));
    let t34 = t12 * (t30 + t31);
    let t35 = p[9] + p[11] * (T::lit(100.0) * (T::ONE / (T::ONE + t19 * t19)));
    (
        [
            [T::ZERO, T::ZERO, T::ONE, T::ZERO],
            [T::ZERO, T::ZERO, T::ZERO, T::ONE],
            [
                t22 * (t8 * t25 - t9 * t24),
                t22 * (t9 * t27 + (t12 * t21 + t8 * t28)) - (t9 * t20 - t8 * t21) * t29,
                t22 * (t9 * t33 + t8 * t32),
                t22 * (t9 * t34 + t8 * t35),
            ],
            [
                t22 * (t8 * t24 - t5 * t25),
                t22 * (t12 * t20 - t8 * t27 - (t21 * t26 + t5 * t28))
                    - (t5 * t21 - t8 * t20) * t29,
                -(t22 * (t5 * t32 + t8 * t33)),
                -(t22 * (t5 * t35 + t8 * t34)),
            ],
        ],
        [[T::ZERO], [T::ZERO], [t22 * (t6 - t7)], [t5 * t22]],
    )
}
/// The mass matrix `M(q)` (symmetric).
#[inline]
#[must_use]
pub fn mass_matrix<T: Real>(x: &[T; 4], p: &[T; 15]) -> [[T; 2]; 2] {
    let t0 = x[1].cos() * (p[1] * (p[2] * p[5]));
    let t1 = p[12] * (p[13] * p[13]);
    let t2 = p[7] + t0 - p[12] * p[13];
    [
        [p[12] + (t1 + (t0 * T::lit(2.0) + (p[1] * (p[2] * p[2]) + (p[6] + p[7])))), t2],
        [t2, p[7] + t1],
    ]
}
/// One shooting interval of length `dt`: 1 explicit RK4 step(s) with `u` held.
#[inline]
#[must_use]
pub fn rk4<T: Real>(x: &[T; 4], u: &[T; 1], p: &[T; 15], dt: T) -> [T; 4] {
    let t0 = dt * T::lit(0.5);
    let t1 = dt * T::lit(0.16666666666666666);
    let (t2, t3) = x[1].sin_cos();
    let t4 = p[1] * (p[2] * p[5]);
    let t5 = t3 * t4;
    let t6 = p[12] * (p[13] * p[13]);
    let t7 = p[1] * (p[2] * p[2]) + (p[6] + p[7]);
    let t8 = p[12] + (t6 + (T::lit(2.0) * t5 + t7));
    let t9 = p[12] * p[13];
    let t10 = p[7] + t5 - t9;
    let t11 = p[7] + t6;
    let (t12, t13) = x[0].sin_cos();
    let t14 = t4 * t2;
    let t15 = p[14] * (p[0] * p[4]);
    let t16 = p[5] * (t3 * t12 + t2 * t13);
    let t17 = p[1] * p[14];
    let t18 = t14 * (T::lit(2.0) * (x[2] * x[3]) + x[3] * x[3])
        - (t12 * t15 + (p[2] * t12 + t16) * t17)
        - (x[2] * p[8] + p[10] * (x[2] * T::lit(100.0)).atan());
    let t19 = u[0] - t14 * (x[2] * x[2]) - t16 * t17
        - (x[3] * p[9] + p[11] * (x[3] * T::lit(100.0)).atan());
    let t20 = T::ONE / (t8 * t11 - t10 * t10);
    let t21 = t20 * (t11 * t18 - t10 * t19);
    let t22 = t20 * (t8 * t19 - t10 * t18);
    let t23 = x[0] + x[2] * t0;
    let t24 = x[1] + x[3] * t0;
    let t25 = x[2] + t0 * t21;
    let t26 = x[3] + t0 * t22;
    let (t27, t28) = t24.sin_cos();
    let t29 = t4 * t28;
    let t30 = p[12] + (t6 + (t7 + T::lit(2.0) * t29));
    let t31 = p[7] + t29 - t9;
    let (t32, t33) = t23.sin_cos();
    let t34 = t4 * t27;
    let t35 = p[5] * (t28 * t32 + t27 * t33);
    let t36 = t34 * (T::lit(2.0) * (t25 * t26) + t26 * t26)
        - (t15 * t32 + t17 * (p[2] * t32 + t35))
        - (p[8] * t25 + p[10] * (T::lit(100.0) * t25).atan());
    let t37 = u[0] - t34 * (t25 * t25) - t17 * t35
        - (p[9] * t26 + p[11] * (T::lit(100.0) * t26).atan());
    let t38 = T::ONE / (t11 * t30 - t31 * t31);
    let t39 = t38 * (t11 * t36 - t31 * t37);
    let t40 = t38 * (t30 * t37 - t31 * t36);
    let t41 = x[0] + t0 * t25;
    let t42 = x[1] + t0 * t26;
    let t43 = x[2] + t0 * t39;
    let t44 = x[3] + t0 * t40;
    let (t45, t46) = t42.sin_cos();
    let t47 = t4 * t46;
    let t48 = p[12] + (t6 + (t7 + T::lit(2.0) * t47));
    let t49 = p[7] + t47 - t9;
    let (t50, t51) = t41.sin_cos();
    let t52 = t4 * t45;
    let t53 = p[5] * (t46 * t50 + t45 * t51);
    let t54 = t52 * (T::lit(2.0) * (t43 * t44) + t44 * t44)
        - (t15 * t50 + t17 * (p[2] * t50 + t53))
        - (p[8] * t43 + p[10] * (T::lit(100.0) * t43).atan());
    let t55 = u[0] - t52 * (t43 * t43) - t17 * t53
        - (p[9] * t44 + p[11] * (T::lit(100.0) * t44).atan());
    let t56 = T::ONE / (t11 * t48 - t49 * t49);
    let t57 = t56 * (t11 * t54 - t49 * t55);
    let t58 = t56 * (t48 * t55 - t49 * t54);
    let t59 = x[0] + dt * t43;
    let t60 = x[1] + dt * t44;
    let t61 = x[2] + dt * t57;
    let t62 = x[3] + dt * t58;
    let (t63, t64) = t60.sin_cos();
    let t65 = t4 * t64;
    let t66 = p[12] + (t6 + (t7 + T::lit(2.0) * t65));
    let t67 = p[7] + t65 - t9;
    let (t68, t69) = t59.sin_cos();
    let t70 = t4 * t63;
    let t71 = p[5] * (t64 * t68 + t63 * t69);
    let t72 = t70 * (T::lit(2.0) * (t61 * t62) + t62 * t62)
        - (t15 * t68 + t17 * (p[2] * t68 + t71))
        - (p[8] * t61 + p[10] * (T::lit(100.0) * t61).atan());
    let t73 = u[0] - t70 * (t61 * t61) - t17 * t71
        - (p[9] * t62 + p[11] * (T::lit(100.0) * t62).atan());
    let t74 = T::ONE / (t11 * t66 - t67 * t67);
    [
        x[0] + t1 * (T::lit(2.0) * (t25 + t43) + (x[2] + t61)),
        x[1] + t1 * (T::lit(2.0) * (t26 + t44) + (x[3] + t62)),
        x[2] + t1 * (T::lit(2.0) * (t39 + t57) + (t21 + t74 * (t11 * t72 - t67 * t73))),
        x[3] + t1 * (T::lit(2.0) * (t40 + t58) + (t22 + t74 * (t66 * t73 - t67 * t72))),
    ]
}
/// [`rk4`] with its sensitivities `A = d x_next / d x` and `B = d x_next / d u`.
#[inline]
#[must_use]
pub fn rk4_sensitivity<T: Real>(
    x: &[T; 4],
    u: &[T; 1],
    p: &[T; 15],
    dt: T,
) -> Sensitivity<T, NX, NU> {
    let t0 = dt * T::lit(0.5);
    let t1 = dt * T::lit(0.16666666666666666);
    let (t2, t3) = x[1].sin_cos();
    let t4 = p[1] * (p[2] * p[5]);
    let t5 = t3 * t4;
    let t6 = p[12] * (p[13] * p[13]);
    let t7 = p[1] * (p[2] * p[2]) + (p[6] + p[7]);
    let t8 = p[12] + (t6 + (T::lit(2.0) * t5 + t7));
    let t9 = p[12] * p[13];
    let t10 = p[7] + t5 - t9;
    let t11 = p[7] + t6;
    let (t12, t13) = x[0].sin_cos();
    let t14 = t4 * t2;
    let t15 = T::lit(2.0) * (x[2] * x[3]) + x[3] * x[3];
    let t16 = x[2] * x[2];
    let t17 = p[14] * (p[0] * p[4]);
    let t18 = p[5] * (t3 * t12 + t2 * t13);
    let t19 = p[1] * p[14];
    let t20 = x[2] * T::lit(100.0);
    let t21 = x[3] * T::lit(100.0);
    let t22 = t14 * t15 - (t12 * t17 + (p[2] * t12 + t18) * t19)
        - (x[2] * p[8] + p[10] * t20.atan());
    let t23 = u[0] - t14 * t16 - t18 * t19 - (x[3] * p[9] + p[11] * t21.atan());
    let t24 = T::ONE / (t8 * t11 - t10 * t10);
    let t25 = t11 * t22 - t10 * t23;
    let t26 = t24 * t25;
    let t27 = t8 * t23 - t10 * t22;
    let t28 = t24 * t27;
    let t29 = x[0] + x[2] * t0;
    let t30 = x[1] + x[3] * t0;
    let t31 = x[2] + t0 * t26;
    let t32 = x[3] + t0 * t28;
    let (t33, t34) = t30.sin_cos();
    let t35 = t4 * t34;
    let t36 = p[12] + (t6 + (t7 + T::lit(2.0) * t35));
    let t37 = p[7] + t35 - t9;
    let (t38, t39) = t29.sin_cos();
    let t40 = t4 * t33;
    let t41 = T::lit(2.0) * (t31 * t32) + t32 * t32;
    let t42 = t31 * t31;
    let t43 = p[5] * (t34 * t38 + t33 * t39);
    let t44 = T::lit(100.0) * t31;
    let t45 = T::lit(100.0) * t32;
    let t46 = t40 * t41 - (t17 * t38 + t19 * (p[2] * t38 + t43))
        - (p[8] * t31 + p[10] * t44.atan());
    let t47 = u[0] - t40 * t42 - t19 * t43 - (p[9] * t32 + p[11] * t45.atan());
    let t48 = T::ONE / (t11 * t36 - t37 * t37);
    let t49 = t11 * t46 - t37 * t47;
    let t50 = t48 * t49;
    let t51 = t36 * t47 - t37 * t46;
    let t52 = t48 * t51;
    let t53 = x[0] + t0 * t31;
    let t54 = x[1] + t0 * t32;
    let t55 = x[2] + t0 * t50;
    let t56 = x[3] + t0 * t52;
    let (t57, t58) = t54.sin_cos();
    let t59 = t4 * t58;
    let t60 = p[12] + (t6 + (t7 + T::lit(2.0) * t59));
    let t61 = p[7] + t59 - t9;
    let (t62, t63) = t53.sin_cos();
    let t64 = t4 * t57;
    let t65 = T::lit(2.0) * (t55 * t56) + t56 * t56;
    let t66 = t55 * t55;
    let t67 = p[5] * (t58 * t62 + t57 * t63);
    let t68 = T::lit(100.0) * t55;
    let t69 = T::lit(100.0) * t56;
    let t70 = t64 * t65 - (t17 * t62 + t19 * (p[2] * t62 + t67))
        - (p[8] * t55 + p[10] * t68.atan());
    let t71 = u[0] - t64 * t66 - t19 * t67 - (p[9] * t56 + p[11] * t69.atan());
    let t72 = T::ONE / (t11 * t60 - t61 * t61);
    let t73 = t11 * t70 - t61 * t71;
    let t74 = t72 * t73;
    let t75 = t60 * t71 - t61 * t70;
    let t76 = t72 * t75;
    let t77 = x[0] + dt * t55;
    let t78 = x[1] + dt * t56;
    let t79 = x[2] + dt * t74;
    let t80 = x[3] + dt * t76;
    let (t81, t82) = t78.sin_cos();
    let t83 = t4 * t82;
    let t84 = p[12] + (t6 + (t7 + T::lit(2.0) * t83));
    let t85 = p[7] + t83 - t9;
    let (t86, t87) = t77.sin_cos();
    let t88 = t4 * t81;
    let t89 = T::lit(2.0) * (t79 * t80) + t80 * t80;
    let t90 = t79 * t79;
    let t91 = p[5] * (t82 * t86 + t81 * t87);
    let t92 = T::lit(100.0) * t79;
    let t93 = T::lit(100.0) * t80;
    let t94 = t88 * t89 - (t17 * t86 + t19 * (p[2] * t86 + t91))
        - (p[8] * t79 + p[10] * t92.atan());
    let t95 = u[0] - t88 * t90 - t19 * t91 - (p[9] * t80 + p[11] * t93.atan());
    let t96 = T::ONE / (t11 * t84 - t85 * t85);
    let t97 = t11 * t94 - t85 * t95;
    let t98 = t84 * t95 - t85 * t94;
    let t99 = T::lit(2.0) * t1;
    let t100 = t1 + t1;
    let t101 = dt * t1;
    let t102 = t72 * t101;
    let t103 = t71 * t102;
    let t104 = t61 * t102;
    let t105 = t11 * t102;
    let t106 = t72 * t72;
    let t107 = t73 * t101 * t106;
    let t108 = T::lit(2.0) * t61;
    let t109 = T::ONE / (T::ONE + t69 * t69);
    let t110 = T::ONE / (T::ONE + t68 * t68);
    let t111 = t19 * t104;
    let t112 = t19 * t105;
    let t113 = p[5] * (t111 - t112);
    let t114 = t64 * t104;
    let t115 = T::lit(2.0) * t55;
    let t116 = t64 * t105;
    let t117 = T::lit(2.0) * t56;
    let t118 = T::lit(2.0) * t116;
    let t119 = t99 - T::lit(100.0) * (p[10] * t105 * t110) - p[8] * t105 + t114 * t115
        + t56 * t118;
    let t120 = T::lit(100.0) * (p[11] * t104 * t109) + p[9] * t104 + t116 * t117
        + t55 * t118;
    let t121 = t63 * (t58 * t113 - (p[2] * t112 + t17 * t105)) - t62 * (t57 * t113);
    let t122 = t58 * (t4 * (t66 * t104 + t65 * t105) + t63 * t113)
        - t57 * (t62 * t113 + t4 * (t107 * t108 - t103 - T::lit(2.0) * (t11 * t107)));
    let t123 = t0 * t120;
    let t124 = t0 * t119;
    let t125 = t48 * t123;
    let t126 = t37 * t125;
    let t127 = t36 * t125;
    let t128 = t48 * t124;
    let t129 = t37 * t128;
    let t130 = t11 * t128;
    let t131 = t130 - t126;
    let t132 = t48 * t48;
    let t133 = (t51 * t123 + t49 * t124) * t132;
    let t134 = T::lit(2.0) * t37;
    let t135 = t129 - t127;
    let t136 = t126 - t130;
    let t137 = T::ONE / (T::ONE + t45 * t45);
    let t138 = T::ONE / (T::ONE + t44 * t44);
    let t139 = t19 * t136;
    let t140 = p[5] * (t19 * t135 + t139);
    let t141 = T::lit(2.0) * t31;
    let t142 = t40 * t131;
    let t143 = T::lit(2.0) * t32;
    let t144 = T::lit(2.0) * t142;
    let t145 = t99 + t0 * t121 + T::lit(100.0) * (p[10] * t136 * t138) + p[8] * t136
        + t40 * t135 * t141 + t32 * t144;
    let t146 = t0 * t122 + T::lit(100.0) * (p[11] * t135 * t137) + p[9] * t135
        + t142 * t143 + t31 * t144;
    let t147 = t39 * (p[2] * t139 + t17 * t136 + t34 * t140) - t38 * (t33 * t140);
    let t148 = t34 * (t4 * (t42 * t135 + t41 * t131) + t39 * t140)
        - t33
            * (t38 * t140
                + t4
                    * (t133 * t134 - (t46 * t125 + t47 * t128)
                        + T::lit(2.0) * (t47 * t125 - t11 * t133)));
    let t149 = t0 * t146;
    let t150 = t0 * t145;
    let t151 = t24 * t149;
    let t152 = t10 * t151;
    let t153 = t8 * t151;
    let t154 = t24 * t150;
    let t155 = t10 * t154;
    let t156 = t11 * t154;
    let t157 = t156 - t152;
    let t158 = t24 * t24;
    let t159 = (t27 * t149 + t25 * t150) * t158;
    let t160 = T::lit(2.0) * t10;
    let t161 = t155 - t153;
    let t162 = t152 - t156;
    let t163 = T::ONE / (T::ONE + t21 * t21);
    let t164 = T::ONE / (T::ONE + t20 * t20);
    let t165 = t19 * t162;
    let t166 = p[5] * (t19 * t161 + t165);
    let t167 = x[2] * T::lit(2.0);
    let t168 = t14 * t157;
    let t169 = x[3] * T::lit(2.0);
    let t170 = T::lit(2.0) * t168;
    let t171 = t60 * t102;
    let t172 = t106 * (t75 * t101);
    let t173 = p[5] * (t111 - t19 * t171);
    let t174 = T::lit(2.0) * t114;
    let t175 = T::lit(100.0) * (t110 * (p[10] * t104)) + p[8] * t104
        - t115 * (t64 * t171) - t56 * t174;
    let t176 = t99 - T::lit(100.0) * (t109 * (p[11] * t171)) - p[9] * t171 - t114 * t117
        - t55 * t174;
    let t177 = t63 * (p[2] * t111 + t17 * t104 + t58 * t173) - t62 * (t57 * t173);
    let t178 = t58 * (t63 * t173 - t4 * (t66 * t171 + t65 * t104))
        - t57
            * (t62 * t173
                + t4 * (t108 * t172 - t70 * t102 + T::lit(2.0) * (t103 - t11 * t172)));
    let t179 = t0 * t176;
    let t180 = t0 * t175;
    let t181 = t48 * t179;
    let t182 = t37 * t181;
    let t183 = t36 * t181;
    let t184 = t48 * t180;
    let t185 = t37 * t184;
    let t186 = t11 * t184;
    let t187 = t186 - t182;
    let t188 = t132 * (t51 * t179 + t49 * t180);
    let t189 = t185 - t183;
    let t190 = t182 - t186;
    let t191 = t19 * t190;
    let t192 = p[5] * (t19 * t189 + t191);
    let t193 = t40 * t187;
    let t194 = T::lit(2.0) * t193;
    let t195 = t0 * t177 + T::lit(100.0) * (t138 * (p[10] * t190)) + p[8] * t190
        + t141 * (t40 * t189) + t32 * t194;
    let t196 = t99 + t0 * t178 + T::lit(100.0) * (t137 * (p[11] * t189)) + p[9] * t189
        + t143 * t193 + t31 * t194;
    let t197 = t39 * (p[2] * t191 + t17 * t190 + t34 * t192) - t38 * (t33 * t192);
    let t198 = t34 * (t4 * (t42 * t189 + t41 * t187) + t39 * t192)
        - t33
            * (t38 * t192
                + t4
                    * (t134 * t188 - (t46 * t181 + t47 * t184)
                        + T::lit(2.0) * (t47 * t181 - t11 * t188)));
    let t199 = t0 * t196;
    let t200 = t0 * t195;
    let t201 = t24 * t199;
    let t202 = t10 * t201;
    let t203 = t8 * t201;
    let t204 = t24 * t200;
    let t205 = t10 * t204;
    let t206 = t11 * t204;
    let t207 = t206 - t202;
    let t208 = t158 * (t27 * t199 + t25 * t200);
    let t209 = t205 - t203;
    let t210 = t202 - t206;
    let t211 = t19 * t210;
    let t212 = p[5] * (t19 * t209 + t211);
    let t213 = t14 * t207;
    let t214 = T::lit(2.0) * t213;
    let t215 = t1 * t96;
    let t216 = t95 * t215;
    let t217 = t85 * t215;
    let t218 = t11 * t215;
    let t219 = t96 * t96;
    let t220 = t1 * t97 * t219;
    let t221 = T::lit(2.0) * t85;
    let t222 = T::ONE / (T::ONE + t93 * t93);
    let t223 = T::ONE / (T::ONE + t92 * t92);
    let t224 = t19 * t217;
    let t225 = t19 * t218;
    let t226 = p[5] * (t224 - t225);
    let t227 = t88 * t217;
    let t228 = T::lit(2.0) * t79;
    let t229 = t88 * t218;
    let t230 = T::lit(2.0) * t80;
    let t231 = T::lit(2.0) * t229;
    let t232 = t227 * t228 - (T::lit(100.0) * (p[10] * t218 * t223) + p[8] * t218)
        + t80 * t231;
    let t233 = T::lit(100.0) * (p[11] * t217 * t222) + p[9] * t217 + t229 * t230
        + t79 * t231;
    let t234 = t87 * (t82 * t226 - (p[2] * t225 + t17 * t218)) - t86 * (t81 * t226);
    let t235 = t82 * (t4 * (t90 * t217 + t89 * t218) + t87 * t226)
        - t81 * (t86 * t226 + t4 * (t220 * t221 - t216 - T::lit(2.0) * (t11 * t220)));
    let t236 = dt * t233;
    let t237 = t99 + dt * t232;
    let t238 = t72 * t236;
    let t239 = t61 * t238;
    let t240 = t60 * t238;
    let t241 = t72 * t237;
    let t242 = t61 * t241;
    let t243 = t11 * t241;
    let t244 = t243 - t239;
    let t245 = t106 * (t75 * t236 + t73 * t237);
    let t246 = t242 - t240;
    let t247 = t239 - t243;
    let t248 = t19 * t247;
    let t249 = p[5] * (t19 * t246 + t248);
    let t250 = t64 * t244;
    let t251 = T::lit(2.0) * t250;
    let t252 = dt * t234 + T::lit(100.0) * (t110 * (p[10] * t247)) + p[8] * t247
        + t115 * (t64 * t246) + t56 * t251;
    let t253 = dt * t235 + T::lit(100.0) * (t109 * (p[11] * t246)) + p[9] * t246
        + t117 * t250 + t55 * t251;
    let t254 = t63 * (p[2] * t248 + t17 * t247 + t58 * t249) - t62 * (t57 * t249);
    let t255 = t58 * (t4 * (t66 * t246 + t65 * t244) + t63 * t249)
        - t57
            * (t62 * t249
                + t4
                    * (t108 * t245 - (t70 * t238 + t71 * t241)
                        + T::lit(2.0) * (t71 * t238 - t11 * t245)));
    let t256 = t0 * t253;
    let t257 = t99 + t0 * t252;
    let t258 = t48 * t256;
    let t259 = t37 * t258;
    let t260 = t36 * t258;
    let t261 = t48 * t257;
    let t262 = t37 * t261;
    let t263 = t11 * t261;
    let t264 = t263 - t259;
    let t265 = t132 * (t51 * t256 + t49 * t257);
    let t266 = t262 - t260;
    let t267 = t259 - t263;
    let t268 = t19 * t267;
    let t269 = p[5] * (t19 * t266 + t268);
    let t270 = t40 * t264;
    let t271 = T::lit(2.0) * t270;
    let t272 = t0 * t254 + T::lit(100.0) * (t138 * (p[10] * t267)) + p[8] * t267
        + t141 * (t40 * t266) + t32 * t271;
    let t273 = t0 * t255 + T::lit(100.0) * (t137 * (p[11] * t266)) + p[9] * t266
        + t143 * t270 + t31 * t271;
    let t274 = t39 * (p[2] * t268 + t17 * t267 + t34 * t269) - t38 * (t33 * t269);
    let t275 = t34 * (t4 * (t42 * t266 + t41 * t264) + t39 * t269)
        - t33
            * (t38 * t269
                + t4
                    * (t134 * t265 - (t46 * t258 + t47 * t261)
                        + T::lit(2.0) * (t47 * t258 - t11 * t265)));
    let t276 = t0 * t273;
    let t277 = t1 + t0 * t272;
    let t278 = t24 * t276;
    let t279 = t10 * t278;
    let t280 = t8 * t278;
    let t281 = t24 * t277;
    let t282 = t10 * t281;
    let t283 = t11 * t281;
    let t284 = t283 - t279;
    let t285 = t158 * (t27 * t276 + t25 * t277);
    let t286 = t282 - t280;
    let t287 = t279 - t283;
    let t288 = t19 * t287;
    let t289 = p[5] * (t19 * t286 + t288);
    let t290 = t14 * t284;
    let t291 = T::lit(2.0) * t290;
    let t292 = t84 * t215;
    let t293 = t219 * (t1 * t98);
    let t294 = p[5] * (t224 - t19 * t292);
    let t295 = T::lit(2.0) * t227;
    let t296 = T::lit(100.0) * (t223 * (p[10] * t217)) + p[8] * t217
        - t228 * (t88 * t292) - t80 * t295;
    let t297 = T::lit(100.0) * (t222 * (p[11] * t292)) + p[9] * t292 + t227 * t230
        + t79 * t295;
    let t298 = t87 * (p[2] * t224 + t17 * t217 + t82 * t294) - t86 * (t81 * t294);
    let t299 = t82 * (t87 * t294 - t4 * (t90 * t292 + t89 * t217))
        - t81
            * (t86 * t294
                + t4 * (t221 * t293 - t94 * t215 + T::lit(2.0) * (t216 - t11 * t293)));
    let t300 = t99 - dt * t297;
    let t301 = dt * t296;
    let t302 = t72 * t300;
    let t303 = t61 * t302;
    let t304 = t60 * t302;
    let t305 = t72 * t301;
    let t306 = t61 * t305;
    let t307 = t11 * t305;
    let t308 = t307 - t303;
    let t309 = t106 * (t75 * t300 + t73 * t301);
    let t310 = t306 - t304;
    let t311 = t303 - t307;
    let t312 = t19 * t311;
    let t313 = p[5] * (t19 * t310 + t312);
    let t314 = t64 * t308;
    let t315 = T::lit(2.0) * t314;
    let t316 = dt * t298 + T::lit(100.0) * (t110 * (p[10] * t311)) + p[8] * t311
        + t115 * (t64 * t310) + t56 * t315;
    let t317 = dt * t299 + T::lit(100.0) * (t109 * (p[11] * t310)) + p[9] * t310
        + t117 * t314 + t55 * t315;
    let t318 = t63 * (p[2] * t312 + t17 * t311 + t58 * t313) - t62 * (t57 * t313);
    let t319 = t58 * (t4 * (t66 * t310 + t65 * t308) + t63 * t313)
        - t57
            * (t62 * t313
                + t4
                    * (t108 * t309 - (t70 * t302 + t71 * t305)
                        + T::lit(2.0) * (t71 * t302 - t11 * t309)));
    let t320 = t99 + t0 * t317;
    let t321 = t0 * t316;
    let t322 = t48 * t320;
    let t323 = t37 * t322;
    let t324 = t36 * t322;
    let t325 = t48 * t321;
    let t326 = t37 * t325;
    let t327 = t11 * t325;
    let t328 = t327 - t323;
    let t329 = t132 * (t51 * t320 + t49 * t321);
    let t330 = t326 - t324;
    let t331 = t323 - t327;
    let t332 = t19 * t331;
    let t333 = p[5] * (t19 * t330 + t332);
    let t334 = t40 * t328;
    let t335 = T::lit(2.0) * t334;
    let t336 = t0 * t318 + T::lit(100.0) * (t138 * (p[10] * t331)) + p[8] * t331
        + t141 * (t40 * t330) + t32 * t335;
    let t337 = t0 * t319 + T::lit(100.0) * (t137 * (p[11] * t330)) + p[9] * t330
        + t143 * t334 + t31 * t335;
    let t338 = t39 * (p[2] * t332 + t17 * t331 + t34 * t333) - t38 * (t33 * t333);
    let t339 = t34 * (t4 * (t42 * t330 + t41 * t328) + t39 * t333)
        - t33
            * (t38 * t333
                + t4
                    * (t134 * t329 - (t46 * t322 + t47 * t325)
                        + T::lit(2.0) * (t47 * t322 - t11 * t329)));
    let t340 = t1 + t0 * t337;
    let t341 = t0 * t336;
    let t342 = t24 * t340;
    let t343 = t10 * t342;
    let t344 = t8 * t342;
    let t345 = t24 * t341;
    let t346 = t10 * t345;
    let t347 = t11 * t345;
    let t348 = t347 - t343;
    let t349 = t158 * (t27 * t340 + t25 * t341);
    let t350 = t346 - t344;
    let t351 = t343 - t347;
    let t352 = t19 * t351;
    let t353 = p[5] * (t19 * t350 + t352);
    let t354 = t14 * t348;
    let t355 = T::lit(2.0) * t354;
    Sensitivity {
        x_next: [
            x[0] + t1 * (T::lit(2.0) * (t31 + t55) + (x[2] + t79)),
            x[1] + t1 * (T::lit(2.0) * (t32 + t56) + (x[3] + t80)),
            x[2] + t1 * (T::lit(2.0) * (t50 + t74) + (t26 + t96 * t97)),
            x[3] + t1 * (T::lit(2.0) * (t52 + t76) + (t28 + t96 * t98)),
        ],
        a: [
            [
                T::ONE + t121 + t147 - t12 * (t2 * t166)
                    + t13 * (p[2] * t165 + t17 * t162 + t3 * t166),
                t122 + t148 + t3 * (t4 * (t16 * t161 + t15 * t157) + t13 * t166)
                    - t2
                        * (t12 * t166
                            + t4
                                * (t159 * t160 - (t22 * t151 + t23 * t154)
                                    + T::lit(2.0) * (t23 * t151 - t11 * t159))),
                t100 + t119 + t145 + t0 * t147 + T::lit(100.0) * (p[10] * t162 * t164)
                    + p[8] * t162 + t14 * t161 * t167 + x[3] * t170,
                t120 + t146 + t0 * t148 + T::lit(100.0) * (p[11] * t161 * t163)
                    + p[9] * t161 + t168 * t169 + x[2] * t170,
            ],
            [
                t177 + t197 - t12 * (t2 * t212)
                    + t13 * (p[2] * t211 + t17 * t210 + t3 * t212),
                T::ONE + t178 + t198 + t3 * (t4 * (t16 * t209 + t15 * t207) + t13 * t212)
                    - t2
                        * (t12 * t212
                            + t4
                                * (t160 * t208 - (t22 * t201 + t23 * t204)
                                    + T::lit(2.0) * (t23 * t201 - t11 * t208))),
                t175 + t195 + t0 * t197 + T::lit(100.0) * (t164 * (p[10] * t210))
                    + p[8] * t210 + t167 * (t14 * t209) + x[3] * t214,
                t100 + t176 + t196 + t0 * t198 + T::lit(100.0) * (t163 * (p[11] * t209))
                    + p[9] * t209 + t169 * t213 + x[2] * t214,
            ],
            [
                t234 + t254 + t274 - t12 * (t2 * t289)
                    + t13 * (p[2] * t288 + t17 * t287 + t3 * t289),
                t235 + t255 + t275 + t3 * (t4 * (t16 * t286 + t15 * t284) + t13 * t289)
                    - t2
                        * (t12 * t289
                            + t4
                                * (t160 * t285 - (t22 * t278 + t23 * t281)
                                    + T::lit(2.0) * (t23 * t278 - t11 * t285))),
                T::ONE + t232 + t252 + t272 + t0 * t274
                    + T::lit(100.0) * (t164 * (p[10] * t287)) + p[8] * t287
                    + t167 * (t14 * t286) + x[3] * t291,
                t233 + t253 + t273 + t0 * t275 + T::lit(100.0) * (t163 * (p[11] * t286))
                    + p[9] * t286 + t169 * t290 + x[2] * t291,
            ],
            [
                t298 + t318 + t338 - t12 * (t2 * t353)
                    + t13 * (p[2] * t352 + t17 * t351 + t3 * t353),
                t299 + t319 + t339 + t3 * (t4 * (t16 * t350 + t15 * t348) + t13 * t353)
                    - t2
                        * (t12 * t353
                            + t4
                                * (t160 * t349 - (t22 * t342 + t23 * t345)
                                    + T::lit(2.0) * (t23 * t342 - t11 * t349))),
                t296 + t316 + t336 + t0 * t338 + T::lit(100.0) * (t164 * (p[10] * t351))
                    + p[8] * t351 + t167 * (t14 * t350) + x[3] * t355,
                T::ONE - t297 + t317 + t337 + t0 * t339
                    + T::lit(100.0) * (t163 * (p[11] * t350)) + p[9] * t350 + t169 * t354
                    + x[2] * t355,
            ],
        ],
        b: [
            [t127 - t129 - t104 + (t153 - t155)],
            [t171 + (t183 - t185) + (t203 - t205)],
            [t240 - t242 - t217 + (t260 - t262) + (t280 - t282)],
            [t292 + (t304 - t306) + (t324 - t326) + (t344 - t346)],
        ],
    }
}
/// The total energy `1/2 dq^T M dq + E_pot`.
#[inline]
#[must_use]
pub fn energy<T: Real>(x: &[T; 4], p: &[T; 15]) -> T {
    let (t0, t1) = x[1].sin_cos();
    let t2 = t1 * (p[1] * (p[2] * p[5]));
    let t3 = p[12] * (p[13] * p[13]);
    let (t4, t5) = x[0].sin_cos();
    ((p[7] + t3) * (x[3] * x[3])
        + ((p[12] + (t3 + (t2 * T::lit(2.0) + (p[1] * (p[2] * p[2]) + (p[6] + p[7])))))
            * (x[2] * x[2])
            + T::lit(2.0) * ((p[7] + t2 - p[12] * p[13]) * (x[2] * x[3])))) * T::lit(0.5)
        - (t5 * (p[14] * (p[0] * p[4]))
            + (p[2] * t5 + p[5] * (t1 * t5 - t4 * t0)) * (p[1] * p[14]))
}
/// The end-effector position `(x, y)`; `y` is its height above the shoulder.
#[inline]
#[must_use]
pub fn end_effector<T: Real>(x: &[T; 4], p: &[T; 15]) -> [T; 2] {
    let (t0, t1) = x[0].sin_cos();
    let (t2, t3) = x[1].sin_cos();
    [p[2] * t0 + p[3] * (t0 * t3 + t1 * t2), -(p[2] * t1 + p[3] * (t1 * t3 - t0 * t2))]
}
/// Gauss-Newton model of `1/2 r^T W r`, `r = x - x_ref`, `W = diag(w)`.
#[inline]
#[must_use]
pub fn state_cost_linear<T: Real>(
    x: &[T; 4],
    x_ref: &[T; 4],
    w: &[T; 4],
    _p: &[T; 15],
) -> StateQuadratic<T, NX> {
    let t0 = x[0] - x_ref[0];
    let t1 = x[1] - x_ref[1];
    let t2 = x[2] - x_ref[2];
    let t3 = x[3] - x_ref[3];
    let t4 = w[0] * t0;
    let t5 = w[1] * t1;
    let t6 = w[2] * t2;
    let t7 = w[3] * t3;
    StateQuadratic {
        value: (t0 * t4 + t1 * t5 + t2 * t6 + t3 * t7) * T::lit(0.5),
        grad: [t4, t5, t6, t7],
        hess: [
            [w[0], T::ZERO, T::ZERO, T::ZERO],
            [T::ZERO, w[1], T::ZERO, T::ZERO],
            [T::ZERO, T::ZERO, w[2], T::ZERO],
            [T::ZERO, T::ZERO, T::ZERO, w[3]],
        ],
    }
}
/// Gauss-Newton model of `1/2 r^T W r` on the angle embedding
/// `r = (sin q1 - sin q1r, cos q1 - cos q1r, sin q2 - sin q2r, cos q2 - cos q2r,
/// dq1 - dq1r, dq2 - dq2r)`, `W = diag(w0, w0, w1, w1, w2, w3)`.
#[inline]
#[must_use]
pub fn state_cost_embedding<T: Real>(
    x: &[T; 4],
    x_ref: &[T; 4],
    w: &[T; 4],
    _p: &[T; 15],
) -> StateQuadratic<T, NX> {
    let (t0, t1) = x[0].sin_cos();
    let (t2, t3) = x_ref[0].sin_cos();
    let t4 = t0 - t2;
    let t5 = t1 - t3;
    let (t6, t7) = x[1].sin_cos();
    let (t8, t9) = x_ref[1].sin_cos();
    let t10 = t6 - t8;
    let t11 = t7 - t9;
    let t12 = x[2] - x_ref[2];
    let t13 = x[3] - x_ref[3];
    let t14 = w[0] * t4;
    let t15 = w[0] * t5;
    let t16 = w[1] * t10;
    let t17 = w[1] * t11;
    let t18 = w[2] * t12;
    let t19 = w[3] * t13;
    StateQuadratic {
        value: (t4 * t14 + t5 * t15 + t10 * t16 + t11 * t17 + t12 * t18 + t13 * t19)
            * T::lit(0.5),
        grad: [t1 * t14 - t0 * t15, t7 * t16 - t6 * t17, t18, t19],
        hess: [
            [t1 * (w[0] * t1) + t0 * (w[0] * t0), T::ZERO, T::ZERO, T::ZERO],
            [T::ZERO, t7 * (w[1] * t7) + t6 * (w[1] * t6), T::ZERO, T::ZERO],
            [T::ZERO, T::ZERO, w[2], T::ZERO],
            [T::ZERO, T::ZERO, T::ZERO, w[3]],
        ],
    }
}
/// Gauss-Newton model of `1/2 w0 (E(x) - E(x_ref))^2` (total energy `E`).
#[inline]
#[must_use]
pub fn state_cost_energy<T: Real>(
    x: &[T; 4],
    x_ref: &[T; 4],
    w: &[T; 4],
    p: &[T; 15],
) -> StateQuadratic<T, NX> {
    let (t0, t1) = x[1].sin_cos();
    let t2 = p[1] * (p[2] * p[5]);
    let t3 = t1 * t2;
    let t4 = p[12] * (p[13] * p[13]);
    let t5 = p[1] * (p[2] * p[2]) + (p[6] + p[7]);
    let t6 = p[12] + (t4 + (t3 * T::lit(2.0) + t5));
    let t7 = p[12] * p[13];
    let t8 = p[7] + t3 - t7;
    let t9 = p[7] + t4;
    let t10 = x[2] * x[2];
    let t11 = x[2] * x[3];
    let (t12, t13) = x[0].sin_cos();
    let t14 = p[14] * (p[0] * p[4]);
    let t15 = p[1] * p[14];
    let (t16, t17) = x_ref[1].sin_cos();
    let t18 = t2 * t17;
    let (t19, t20) = x_ref[0].sin_cos();
    let t21 = (t9 * (x[3] * x[3]) + (t6 * t10 + T::lit(2.0) * (t8 * t11))) * T::lit(0.5)
        - (t13 * t14 + (p[2] * t13 + p[5] * (t1 * t13 - t12 * t0)) * t15)
        - (T::lit(0.5)
            * (t9 * (x_ref[3] * x_ref[3])
                + ((p[12] + (t4 + (t5 + T::lit(2.0) * t18))) * (x_ref[2] * x_ref[2])
                    + T::lit(2.0) * ((p[7] + t18 - t7) * (x_ref[2] * x_ref[3]))))
            - (t14 * t20 + t15 * (p[2] * t20 + p[5] * (t17 * t20 - t19 * t16))));
    let t22 = p[5] * t15;
    let t23 = t13 * (t0 * t22) + t12 * (t14 + p[2] * t15 + t1 * t22);
    let t24 = x[2] * t8 + t9 * T::lit(0.5) * (x[3] * T::lit(2.0));
    let t25 = x[3] * t8 + t6 * T::lit(0.5) * (x[2] * T::lit(2.0));
    let t26 = t1 * (t12 * t22)
        - t0 * (t2 * (t11 + T::lit(2.0) * (t10 * T::lit(0.5))) - t13 * t22);
    let t27 = w[0] * t21;
    let t28 = w[0] * t26;
    let t29 = w[0] * t25;
    let t30 = w[0] * t24;
    let t31 = t23 * t28;
    let t32 = t23 * t29;
    let t33 = t23 * t30;
    let t34 = t26 * t29;
    let t35 = t26 * t30;
    let t36 = t25 * t30;
    StateQuadratic {
        value: T::lit(0.5) * (t21 * t27),
        grad: [t23 * t27, t26 * t27, t25 * t27, t24 * t27],
        hess: [
            [t23 * (w[0] * t23), t31, t32, t33],
            [t31, t26 * t28, t34, t35],
            [t32, t34, t25 * t29, t36],
            [t33, t35, t36, t24 * t30],
        ],
    }
}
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
    fn discrete_sensitivity(
        &self,
        x: &[T; NX],
        u: &[T; NU],
        dt: T,
    ) -> Sensitivity<T, NX, NU> {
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
