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

use nalgebra::{DMatrix, Matrix3, Matrix6, Vector3, Vector6};

use crate::data::Data;
use crate::kinematics::{update_transforms, update_world_placements};
use crate::model::Model;
use crate::spatial::{cross_force, cross_motion, skew, Rbi};
use crate::spd::{ltl_factor, ltl_solve};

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
    /// Each body's own world inertia (compact).
    iw: Vec<Rbi<f64>>,
    /// The tree (parents) and M's LᵀL factor: L (n², row-major) and 1/L_ii (n), after
    /// [`aba_derivatives`].
    parents: Vec<Option<usize>>,
    l: Vec<f64>,
    inv_diag: Vec<f64>,
    /// q̈ scratch (n).
    qdd: Vec<f64>,
    /// Per joint j: c_j = Ycrb_j J_j and e_j = dY_jᵀ J_j − J_j ×* H_j (the k ⪯ j terms).
    cj: Vec<Vector6<f64>>,
    ej: Vec<Vector6<f64>>,
    j: Vec<Vector6<f64>>,
    v: Vec<Vector6<f64>>,
    a: Vec<Vector6<f64>>,
    /// Subtree sums (world frame): Ycrb, dY, H, F.
    ycrb: Vec<Rbi<f64>>,
    dy: Vec<InertiaRate>,
    h: Vec<Vector6<f64>>,
    f: Vec<Vector6<f64>>,
    dvdq: Vec<Vector6<f64>>,
    dadq: Vec<Vector6<f64>>,
    /// `ancestor[k * n + j]`: k ⪯ j.
    ancestor: Vec<bool>,
}

impl RneaDerivativesData {
    /// World joint motions Jⱼ = [ωⱼ; vⱼ] of the last call (length n).
    pub fn world_motions(&self) -> &[Vector6<f64>] {
        &self.j
    }
    /// World spatial body velocities of the last call (length n).
    pub fn world_velocities(&self) -> &[Vector6<f64>] {
        &self.v
    }
    /// Factors the M of the last [`rnea_derivatives`] as LᵀL (see [`Self::factor`]); false
    /// when M is not positive definite.
    pub fn factor_mass_matrix(&mut self) -> bool {
        ltl_factor(&self.m, &self.parents, &mut self.l, &mut self.inv_diag)
    }
    /// M's LᵀL factor from the last [`aba_derivatives`]: (L row-major n², 1/L_ii, parents), for
    /// [`crate::spd::ltl_solve`] and [`crate::spd::ltl_solve_rows`].
    pub fn factor(&self) -> (&[f64], &[f64], &[Option<usize>]) {
        (&self.l, &self.inv_diag, &self.parents)
    }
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
        Self {
            dtau_dq: DMatrix::zeros(n, n),
            dtau_dv: DMatrix::zeros(n, n),
            m: DMatrix::zeros(n, n),
            iw: vec![Rbi::of(&crate::spatial::Inertia::zero()); n],
            parents: model.bodies.iter().map(|b| b.parent).collect(),
            l: vec![0.0; n * n],
            inv_diag: vec![0.0; n],
            qdd: vec![0.0; n],
            cj: vec![z6; n],
            ej: vec![z6; n],
            j: vec![z6; n],
            v: vec![z6; n],
            a: vec![z6; n],
            ycrb: vec![Rbi::of(&crate::spatial::Inertia::zero()); n],
            dy: vec![InertiaRate::default(); n],
            h: vec![z6; n],
            f: vec![z6; n],
            dvdq: vec![z6; n],
            dadq: vec![z6; n],
            ancestor,
        }
    }
}

#[cfg(test)]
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

/// The rate İ = v ×* I − I v× of a world inertia I = (m, h, Ī) moving with spatial velocity
/// v = [ω; v_o], in compact form: İ = [[D, \[w\]×], [\[w\]×ᵀ, 0]] with
///   D = \[ω\]×Ī − Ī\[ω\]× − h v_oᵀ − v_o hᵀ + 2(v_o·h)·1 (symmetric),  w = ω × h + m v_o
/// (worked out from the 6×6 product; tested against it). 12 numbers, linear in I, so subtree
/// sums are sums of the parts.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct InertiaRate {
    /// D (3×3 symmetric).
    pub d: Matrix3<f64>,
    /// w.
    pub w: Vector3<f64>,
}

impl InertiaRate {
    /// İ of `i` at velocity `v`.
    pub fn of(i: &Rbi<f64>, v: &Vector6<f64>) -> Self {
        let om = Vector3::new(v[0], v[1], v[2]);
        let vo = Vector3::new(v[3], v[4], v[5]);
        let wx = skew(&om);
        let comm = wx * i.ibar - i.ibar * wx;
        let hv = i.h * vo.transpose();
        let d = comm - hv - hv.transpose() + Matrix3::identity() * (2.0 * vo.dot(&i.h));
        Self {
            d,
            w: om.cross(&i.h) + vo * i.m,
        }
    }
    /// İ x for a motion x = [ω; v]: [Dω + w × v; −w × ω] (İ is symmetric, so also İᵀx).
    #[inline]
    pub fn mul(&self, x: &Vector6<f64>) -> Vector6<f64> {
        let om = Vector3::new(x[0], x[1], x[2]);
        let vo = Vector3::new(x[3], x[4], x[5]);
        let n = self.d * om + self.w.cross(&vo);
        let f = -self.w.cross(&om);
        Vector6::new(n.x, n.y, n.z, f.x, f.y, f.z)
    }
    /// self += o.
    #[inline]
    pub fn add_assign(&mut self, o: &Self) {
        self.d += o.d;
        self.w += o.w;
    }
    /// The 6×6 matrix.
    pub fn matrix(&self) -> Matrix6<f64> {
        let wx = skew(&self.w);
        let mut out = Matrix6::zeros();
        out.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.d);
        out.fixed_view_mut::<3, 3>(0, 3).copy_from(&wx);
        out.fixed_view_mut::<3, 3>(3, 0).copy_from(&wx.transpose());
        out
    }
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
    velocity_terms(model, data, ws, q, qd);
    sum_inertias(model, ws);
    acceleration_terms(model, ws, qd, qdd);
    sum_forces(model, ws, qdd, data.out.as_mut_slice());
    mass_matrix(model, ws);
    pair_terms(model, ws);
}

/// Forward dynamics and its derivatives in one sweep (Pinocchio's `computeABADerivatives`):
/// q̈ = M⁻¹(τ − b(q, q̇)) with M and the bias b = RNEA(q, q̇, 0) from the derivatives' own
/// velocity pass and M factored as LᵀL with the tree's sparsity (no ABA), then ∂τ/∂q, ∂τ/∂q̇ at
/// that q̈ as [`rnea_derivatives`] gives them. Writes q̈ into `data.out`; M and its factor
/// ([`RneaDerivativesData::factor`]) stay in `ws`. False (outputs unspecified) when M is not
/// positive definite.
pub fn aba_derivatives(
    model: &Model,
    data: &mut Data<f64>,
    ws: &mut RneaDerivativesData,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
) -> bool {
    let n = model.nq();
    velocity_terms(model, data, ws, q, qd);
    sum_inertias(model, ws);
    // b = RNEA(q, q̇, 0) and M.
    let zero = &mut ws.qdd[..n];
    zero.fill(0.0);
    let mut qdd = std::mem::take(&mut ws.qdd);
    acceleration_terms(model, ws, qd, &qdd[..n]);
    sum_forces(model, ws, &qdd[..n], data.out.as_mut_slice());
    mass_matrix(model, ws);
    if !ltl_factor(&ws.m, &ws.parents, &mut ws.l, &mut ws.inv_diag) {
        ws.qdd = qdd;
        return false;
    }
    for i in 0..n {
        qdd[i] = tau[i] - data.out[i];
    }
    ltl_solve(&ws.l, &ws.inv_diag, &ws.parents, &mut qdd[..n]);
    acceleration_terms(model, ws, qd, &qdd[..n]);
    sum_forces(model, ws, &qdd[..n], data.out.as_mut_slice());
    pair_terms(model, ws);
    data.out.as_mut_slice().copy_from_slice(&qdd[..n]);
    ws.qdd = qdd;
    true
}

/// Per body, everything that does not depend on q̈: J, v, the world inertia I (compact), h = I v,
/// İ, dVdq; Ycrb, dY, H start as the body's own.
fn velocity_terms(
    model: &Model,
    data: &mut Data<f64>,
    ws: &mut RneaDerivativesData,
    q: &[f64],
    qd: &[f64],
) {
    // World ← body transforms (as body ← world Plücker transforms).
    update_transforms(model, data, q);
    update_world_placements(model, data);
    for i in 0..model.nq() {
        let x = data.x_world[i];
        let jw = x.inv_motion(&data.s[i]);
        let vp = match model.bodies[i].parent {
            Some(p) => ws.v[p],
            None => Vector6::zeros(),
        };
        let v = vp + jw * qd[i];
        // World inertia Xᵀ I X (compact transform), its momentum and its rate İ (compact).
        let iw = x.tr_rbi(&data.rbi[i]);
        ws.dy[i] = InertiaRate::of(&iw, &v);
        ws.h[i] = iw.mul_motion(&v);
        ws.iw[i] = iw;
        ws.ycrb[i] = iw;
        ws.j[i] = jw;
        ws.v[i] = v;
        ws.dvdq[i] = cross_motion(&vp, &jw);
    }
}

/// Subtree sums of Ycrb, dY and H.
fn sum_inertias(model: &Model, ws: &mut RneaDerivativesData) {
    for i in (0..model.nq()).rev() {
        if let Some(p) = model.bodies[i].parent {
            let (y, d, h) = (ws.ycrb[i], ws.dy[i], ws.h[i]);
            ws.ycrb[p].add_assign(&y);
            ws.dy[p].add_assign(&d);
            ws.h[p] += h;
        }
    }
}

/// RNEA's forward pass in world coordinates (gravity as the base's acceleration a₀ = −g):
/// a = a_λ + J q̈ + v × J q̇ (= v_λ × J q̇: J × J = 0), f = I a + v ×* h, and dAdq.
fn acceleration_terms(model: &Model, ws: &mut RneaDerivativesData, qd: &[f64], qdd: &[f64]) {
    let g = model.gravity;
    let a0 = Vector6::new(0.0, 0.0, 0.0, -g.x, -g.y, -g.z);
    for i in 0..model.nq() {
        let (vp, ap) = match model.bodies[i].parent {
            Some(p) => (ws.v[p], ws.a[p]),
            None => (Vector6::zeros(), a0),
        };
        let (jw, v) = (ws.j[i], ws.v[i]);
        let a = ap + jw * qdd[i] + cross_motion(&v, &(jw * qd[i]));
        ws.f[i] = ws.iw[i].mul_motion(&a) + cross_force(&v, &ws.iw[i].mul_motion(&v));
        ws.a[i] = a;
        ws.dadq[i] = cross_motion(&ap, &jw) + cross_motion(&vp, &ws.dvdq[i]);
    }
}

/// Subtree sums F of the body forces and τⱼ = Jⱼ·Fⱼ + armature q̈ⱼ into `tau`.
fn sum_forces(model: &Model, ws: &mut RneaDerivativesData, qdd: &[f64], tau: &mut [f64]) {
    for i in (0..model.nq()).rev() {
        tau[i] = ws.j[i].dot(&ws.f[i]) + model.bodies[i].armature * qdd[i];
        if let Some(p) = model.bodies[i].parent {
            let f = ws.f[i];
            ws.f[p] += f;
        }
    }
}

/// M_kj = J_k·(Ycrb_j J_j) for k ⪯ j (0 for unrelated joints), armature on the diagonal; c_j.
fn mass_matrix(model: &Model, ws: &mut RneaDerivativesData) {
    let n = model.nq();
    for j in 0..n {
        ws.cj[j] = ws.ycrb[j].mul_motion(&ws.j[j]);
    }
    for k in 0..n {
        for j in 0..n {
            if ws.ancestor[k * n + j] {
                let m = ws.j[k].dot(&ws.cj[j]);
                ws.m[(k, j)] = m;
                ws.m[(j, k)] = m;
            } else if !ws.ancestor[j * n + k] {
                ws.m[(j, k)] = 0.0;
            }
        }
        ws.m[(k, k)] += model.bodies[k].armature;
    }
}

/// The pair terms ∂τⱼ/∂qₖ, ∂τⱼ/∂q̇ₖ (module docs), with the c_j of [`mass_matrix`].
fn pair_terms(model: &Model, ws: &mut RneaDerivativesData) {
    let n = model.nq();
    // The per-j terms, once per joint (not per pair).
    for j in 0..n {
        let jj = ws.j[j];
        // dY is symmetric: dYᵀ J = dY J.
        ws.ej[j] = ws.dy[j].mul(&jj) - cross_force(&jj, &ws.h[j]);
    }
    for k in 0..n {
        let (jk, dvk, dak) = (ws.j[k], ws.dvdq[k], ws.dadq[k]);
        // The subtree-of-k columns for strict ancestors j of k.
        let gk = cross_force(&jk, &ws.f[k])
            + cross_force(&dvk, &ws.h[k])
            + ws.dy[k].mul(&dvk)
            + ws.ycrb[k].mul_motion(&dak);
        let kk =
            ws.ycrb[k].mul_motion(&(dvk * 2.0)) + ws.dy[k].mul(&jk) + cross_force(&jk, &ws.h[k]);
        for j in 0..n {
            if ws.ancestor[k * n + j] {
                // k ⪯ j: the subtree of j.
                let (cj, ej) = (ws.cj[j], ws.ej[j]);
                ws.dtau_dq[(j, k)] = ej.dot(&dvk) + cj.dot(&dak);
                ws.dtau_dv[(j, k)] = 2.0 * cj.dot(&dvk) + ej.dot(&jk);
            } else if ws.ancestor[j * n + k] {
                // j ≺ k: the subtree of k.
                ws.dtau_dq[(j, k)] = ws.j[j].dot(&gk);
                ws.dtau_dv[(j, k)] = ws.j[j].dot(&kk);
            } else {
                ws.dtau_dq[(j, k)] = 0.0;
                ws.dtau_dv[(j, k)] = 0.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spatial::Inertia;

    #[test]
    fn the_compact_inertia_rate_equals_the_6x6_formula() {
        for k in 0..20 {
            let t = k as f64;
            let a = Matrix3::from_fn(|i, j| ((i * 3 + j * 5) as f64 + t).sin());
            let body = Inertia {
                mass: 0.4 + 0.2 * t,
                com: Vector3::new(0.2 * t.cos(), -0.1 * t, 0.3),
                inertia_com: a * a.transpose() + Matrix3::identity() * 0.05,
            };
            let i = Rbi::<f64>::of(&body);
            let v = Vector6::from_fn(|r, _| ((r + 2 * k) as f64 * 0.7).cos());
            let im = i.matrix();
            let c = crm(&v);
            let exact = -(c.transpose() * im) - im * c;
            let rate = InertiaRate::of(&i, &v);
            assert!(
                (rate.matrix() - exact).amax() < 1e-12 * exact.amax(),
                "case {k}"
            );
            let x = Vector6::from_fn(|r, _| (r as f64 - t).sin());
            assert!((rate.mul(&x) - exact * x).amax() < 1e-12 * exact.amax());
        }
    }
}
