//! Analytical derivatives of inverse dynamics, ∂τ/∂q and ∂τ/∂q̇ of τ = RNEA(q, q̇, q̈) at fixed
//! q̈ (after Carpentier & Mansard, "Analytical derivatives of rigid body dynamics algorithms",
//! RSS 2018), in O(n) spatial operations plus O(n²) dot products.
//!
//! Everything is in world (base) coordinates, where a joint k's motion Jₖ moves its whole
//! subtree rigidly: ∂Jⱼ/∂qₖ = Jₖ × Jⱼ, and likewise for world inertias. With, per body i,
//! velocity vᵢ, acceleration aᵢ (gravity as a₀ = −g), inertia Iᵢ, momentum hᵢ = Iᵢvᵢ, and the
//! inertia rate İᵢ = vᵢ ×* Iᵢ − Iᵢ vᵢ×; per subtree of j the sums Ycrbⱼ = Σ Iᵢ, dYⱼ = Σ İᵢ,
//! Hⱼ = Σ hᵢ, Fⱼ = Σ fᵢ; per joint k (parent λ) the terms
//!   dVdqₖ = v_λ × Jₖ,  dAdqₖ = a_λ × Jₖ + v_λ × dVdqₖ:
//!
//! for k ⪯ j (k an ancestor of j, or j):
//!   ∂τⱼ/∂qₖ = eⱼ·dVdqₖ + cⱼ·dAdqₖ,         ∂τⱼ/∂q̇ₖ = 2cⱼ·dVdqₖ + eⱼ·Jₖ,
//!   with cⱼ = Ycrbⱼ Jⱼ and eⱼ = dYⱼᵀ Jⱼ − Jⱼ ×* Hⱼ;
//! for j ≺ k (j a strict ancestor of k):
//!   ∂τⱼ/∂qₖ = Jⱼ·(Jₖ ×* Fₖ + dVdqₖ ×* Hₖ + dYₖ dVdqₖ + Ycrbₖ dAdqₖ),
//!   ∂τⱼ/∂q̇ₖ = Jⱼ·(2 Ycrbₖ dVdqₖ + dYₖ Jₖ + Jₖ ×* Hₖ);
//! and 0 when neither is an ancestor of the other. (For k ⪯ j the rigid rotation of the whole
//! subtree, Jⱼ included, leaves Jⱼᵀ Fⱼ unchanged; only the velocity and acceleration the subtree
//! receives from above it, v_λ and a_λ, do not rotate — hence dVdq and dAdq.)
//!
//! External forces are not included (with contacts the plant differentiates by dual numbers).
//! Checked against the dual-number derivatives and central differences in the tests.

use nalgebra::{DMatrix, Matrix6, Vector6};

use crate::data::Data;
use crate::kinematics::update_world_placements;
use crate::model::Model;
use crate::rnea::rnea;
use crate::spatial::{cross_force, cross_motion};

/// Preallocated workspace and results of [`rnea_derivatives`] for one model.
#[derive(Debug, Clone)]
pub struct RneaDerivativesData {
    /// ∂τ/∂q (n×n) [N·m/rad or N/m].
    pub dtau_dq: DMatrix<f64>,
    /// ∂τ/∂q̇ (n×n) [N·m·s/rad or N·s/m].
    pub dtau_dv: DMatrix<f64>,
    /// M(q) = ∂τ/∂q̈ (n×n, armature on the diagonal), a by-product: M_kj = J_k·(Ycrb_j J_j)
    /// for k ⪯ j [kg·m² or kg].
    pub m: DMatrix<f64>,
    /// Per joint j: c_j = Ycrb_j J_j and e_j = dY_jᵀ J_j − J_j ×* H_j (the k ⪯ j terms).
    cj: Vec<Vector6<f64>>,
    ej: Vec<Vector6<f64>>,
    j: Vec<Vector6<f64>>,
    v: Vec<Vector6<f64>>,
    a: Vec<Vector6<f64>>,
    /// Subtree sums (world frame): Ycrb, dY, H, F.
    ycrb: Vec<Matrix6<f64>>,
    dy: Vec<Matrix6<f64>>,
    h: Vec<Vector6<f64>>,
    f: Vec<Vector6<f64>>,
    dvdq: Vec<Vector6<f64>>,
    dadq: Vec<Vector6<f64>>,
    /// `ancestor[k * n + j]`: k ⪯ j.
    ancestor: Vec<bool>,
}

impl RneaDerivativesData {
    /// Workspace for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.nq();
        let mut ancestor = vec![false; n * n];
        for j in 0..n {
            let mut k = Some(j);
            while let Some(kk) = k {
                ancestor[kk * n + j] = true;
                k = model.bodies[kk].parent;
            }
        }
        let z6 = Vector6::zeros();
        let m6 = Matrix6::zeros();
        Self {
            dtau_dq: DMatrix::zeros(n, n),
            dtau_dv: DMatrix::zeros(n, n),
            m: DMatrix::zeros(n, n),
            cj: vec![z6; n],
            ej: vec![z6; n],
            j: vec![z6; n],
            v: vec![z6; n],
            a: vec![z6; n],
            ycrb: vec![m6; n],
            dy: vec![m6; n],
            h: vec![z6; n],
            f: vec![z6; n],
            dvdq: vec![z6; n],
            dadq: vec![z6; n],
            ancestor,
        }
    }
}

/// The motion cross-product matrix m× (6×6), m = [ω; v]: [[ω×, 0], [v×, ω×]].
fn crm(m: &Vector6<f64>) -> Matrix6<f64> {
    let (w, v) = (m.fixed_rows::<3>(0), m.fixed_rows::<3>(3));
    let sw = crate::spatial::skew(&w.into_owned());
    let sv = crate::spatial::skew(&v.into_owned());
    let mut x = Matrix6::zeros();
    x.fixed_view_mut::<3, 3>(0, 0).copy_from(&sw);
    x.fixed_view_mut::<3, 3>(3, 3).copy_from(&sw);
    x.fixed_view_mut::<3, 3>(3, 0).copy_from(&sv);
    x
}

/// ∂τ/∂q into `ws.dtau_dq`, ∂τ/∂q̇ into `ws.dtau_dv` and M(q) into `ws.m` at (q, q̇, q̈) (length
/// n each), with RNEA's own τ left in `data.out`. `data` is the f64 workspace of the same model.
pub fn rnea_derivatives(
    model: &Model,
    data: &mut Data<f64>,
    ws: &mut RneaDerivativesData,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
) {
    let n = model.nq();
    // Body-frame RNEA: v, a (with gravity) and the subtree force sums in data.f.
    rnea(model, data, q, qd, qdd, None);
    let g = model.gravity;
    let a0 = Vector6::new(0.0, 0.0, 0.0, -g.x, -g.y, -g.z);
    // World ← body transforms (as body ← world Plücker transforms).
    update_world_placements(model, data);
    for i in 0..n {
        let x = data.x_world[i];
        ws.j[i] = x.inv_motion(&data.s[i]);
        ws.v[i] = x.inv_motion(&data.v[i]);
        ws.a[i] = x.inv_motion(&data.a[i]);
        ws.f[i] = x.tr_force(&data.f[i]);
        // World inertia Xᵀ I X (compact transform), its momentum and its rate
        // İ = v ×* I − I v× = −(A + Aᵀ) with A = (v×)ᵀ I (I symmetric).
        let iw = x.tr_rbi(&data.rbi[i]).matrix();
        let at = crm(&ws.v[i]).tr_mul(&iw);
        ws.dy[i] = -(at + at.transpose());
        ws.h[i] = iw * ws.v[i];
        ws.ycrb[i] = iw;
        let (vp, ap) = match model.bodies[i].parent {
            Some(p) => (ws.v[p], ws.a[p]),
            None => (Vector6::zeros(), a0),
        };
        ws.dvdq[i] = cross_motion(&vp, &ws.j[i]);
        ws.dadq[i] = cross_motion(&ap, &ws.j[i]) + cross_motion(&vp, &ws.dvdq[i]);
    }
    // Subtree sums (F already is one: RNEA's backward pass accumulated it).
    for i in (0..n).rev() {
        if let Some(p) = model.bodies[i].parent {
            let (y, d, h) = (ws.ycrb[i], ws.dy[i], ws.h[i]);
            ws.ycrb[p] += y;
            ws.dy[p] += d;
            ws.h[p] += h;
        }
    }
    // The per-j terms, once per joint (not per pair).
    for j in 0..n {
        let jj = ws.j[j];
        ws.cj[j] = ws.ycrb[j] * jj;
        ws.ej[j] = ws.dy[j].tr_mul(&jj) - cross_force(&jj, &ws.h[j]);
    }
    for k in 0..n {
        let (jk, dvk, dak) = (ws.j[k], ws.dvdq[k], ws.dadq[k]);
        // The subtree-of-k columns for strict ancestors j of k.
        let gk = cross_force(&jk, &ws.f[k])
            + cross_force(&dvk, &ws.h[k])
            + ws.dy[k] * dvk
            + ws.ycrb[k] * dak;
        let kk = ws.ycrb[k] * (dvk * 2.0) + ws.dy[k] * jk + cross_force(&jk, &ws.h[k]);
        for j in 0..n {
            if ws.ancestor[k * n + j] {
                // k ⪯ j: the subtree of j.
                let (cj, ej) = (ws.cj[j], ws.ej[j]);
                ws.dtau_dq[(j, k)] = ej.dot(&dvk) + cj.dot(&dak);
                ws.dtau_dv[(j, k)] = 2.0 * cj.dot(&dvk) + ej.dot(&jk);
                // M_kj = J_k·Ycrb_j J_j (symmetric).
                let m = jk.dot(&cj);
                ws.m[(k, j)] = m;
                ws.m[(j, k)] = m;
            } else if ws.ancestor[j * n + k] {
                // j ≺ k: the subtree of k.
                ws.dtau_dq[(j, k)] = ws.j[j].dot(&gk);
                ws.dtau_dv[(j, k)] = ws.j[j].dot(&kk);
            } else {
                ws.dtau_dq[(j, k)] = 0.0;
                ws.dtau_dv[(j, k)] = 0.0;
                ws.m[(j, k)] = 0.0;
            }
        }
        ws.m[(k, k)] += model.bodies[k].armature;
    }
}
