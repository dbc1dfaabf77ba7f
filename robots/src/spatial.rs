//! Spatial algebra after Featherstone (Rigid Body Dynamics Algorithms, ch. 2), generic over the
//! scalar so that dual numbers give exact derivatives. Spatial vectors are [angular; linear].

use nalgebra::{Matrix3, Matrix6, RealField, Vector3, Vector6};

/// f64 → T.
#[inline]
pub fn c<T: RealField + Copy>(x: f64) -> T {
    nalgebra::convert(x)
}

/// The skew matrix \[v\]× with \[v\]× w = v × w.
#[inline]
pub fn skew<T: RealField + Copy>(v: &Vector3<T>) -> Matrix3<T> {
    Matrix3::new(
        T::zero(),
        -v.z,
        v.y,
        v.z,
        T::zero(),
        -v.x,
        -v.y,
        v.x,
        T::zero(),
    )
}

/// Rotation matrix from URDF roll–pitch–yaw: R = Rz(yaw) Ry(pitch) Rx(roll).
pub fn rpy(r: f64, p: f64, y: f64) -> Matrix3<f64> {
    *nalgebra::Rotation3::from_euler_angles(r, p, y).matrix()
}

/// Rodrigues: rotation by angle q about the unit axis a (child axes in parent coordinates).
#[inline]
pub fn axis_angle<T: RealField + Copy>(a: &Vector3<T>, q: T) -> Matrix3<T> {
    let (s, co) = (q.sin(), q.cos());
    let k = skew(a);
    Matrix3::identity() + k * s + k * k * (T::one() - co)
}

/// A Plücker coordinate transform B ← A: E rotates A coordinates into B coordinates, r is B's
/// origin in A coordinates. As a 6×6 matrix, X = [[E, 0], [−E\[r\]×, E]].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Xform<T: RealField + Copy> {
    /// Rotation A → B coordinates (3×3).
    pub e: Matrix3<T>,
    /// Origin of B in A coordinates.
    pub r: Vector3<T>,
}

impl<T: RealField + Copy> Xform<T> {
    /// The identity.
    pub fn identity() -> Self {
        Self {
            e: Matrix3::identity(),
            r: Vector3::zeros(),
        }
    }
    /// A frame placed at `p` with axes R (child vectors in parent coordinates: v_A = R v_B).
    pub fn from_placement(rot: &Matrix3<T>, p: &Vector3<T>) -> Self {
        Self {
            e: rot.transpose(),
            r: *p,
        }
    }
    /// Converts the scalar type.
    pub fn cast<U: RealField + Copy>(&self) -> Xform<U>
    where
        T: Into<f64>,
    {
        Xform {
            e: self.e.map(|v| c(v.into())),
            r: self.r.map(|v| c(v.into())),
        }
    }
    /// X m for a motion vector m = [ω; v]: [Eω; E(v − r × ω)].
    #[inline]
    pub fn motion(&self, m: &Vector6<T>) -> Vector6<T> {
        let w = m.fixed_rows::<3>(0).into_owned();
        let v = m.fixed_rows::<3>(3).into_owned();
        let ew = self.e * w;
        let ev = self.e * (v - self.r.cross(&w));
        Vector6::new(ew.x, ew.y, ew.z, ev.x, ev.y, ev.z)
    }
    /// [`Self::motion`] for a rotation of shape K ([`ROT_GENERAL`]; the same numbers up to the
    /// sign of zeros).
    #[inline(always)]
    pub fn motion_shaped<const K: usize>(&self, m: &Vector6<T>) -> Vector6<T> {
        let w = m.fixed_rows::<3>(0).into_owned();
        let v = m.fixed_rows::<3>(3).into_owned();
        let ew = rot_mul::<T, K>(&self.e, &w);
        let ev = rot_mul::<T, K>(&self.e, &(v - self.r.cross(&w)));
        Vector6::new(ew.x, ew.y, ew.z, ev.x, ev.y, ev.z)
    }
    /// X⁻¹ m (B → A) for a motion vector.
    #[inline]
    pub fn inv_motion(&self, m: &Vector6<T>) -> Vector6<T> {
        let w = self.e.tr_mul(&m.fixed_rows::<3>(0).into_owned());
        let v = self.e.tr_mul(&m.fixed_rows::<3>(3).into_owned()) + self.r.cross(&w);
        Vector6::new(w.x, w.y, w.z, v.x, v.y, v.z)
    }
    /// Xᵀ f (B → A) for a force vector f = [n; f]: [Eᵀn + r × Eᵀf; Eᵀf].
    #[inline]
    pub fn tr_force(&self, f: &Vector6<T>) -> Vector6<T> {
        let ff = self.e.tr_mul(&f.fixed_rows::<3>(3).into_owned());
        let n = self.e.tr_mul(&f.fixed_rows::<3>(0).into_owned()) + self.r.cross(&ff);
        Vector6::new(n.x, n.y, n.z, ff.x, ff.y, ff.z)
    }
    /// `self ∘ inner`: first `inner` (B ← A), then `self` (C ← B).
    pub fn compose(&self, inner: &Self) -> Self {
        Self {
            e: self.e * inner.e,
            r: inner.r + inner.e.tr_mul(&self.r),
        }
    }
    /// Xᵀ I X (B → A) for a symmetric spatial inertia I (6×6, rigid or articulated) — the
    /// inertia of the B body expressed in A coordinates — without forming X (Featherstone §2.13):
    /// with I' = blkdiag(Eᵀ, Eᵀ) I blkdiag(E, E) = [[A, B], [Bᵀ, C]] and D = B + \[r\]×C,
    /// Xᵀ I X = [[A + \[r\]×Bᵀ − D\[r\]×, D], [Dᵀ, C]]. About 250 multiply-adds instead of the 432 of
    /// two 6×6 products.
    pub fn tr_inertia(&self, i: &Matrix6<T>) -> Matrix6<T> {
        self.tr_inertia_shaped::<ROT_GENERAL>(i)
    }
    /// [`Self::tr_inertia`] for a rotation of shape K ([`ROT_GENERAL`]): the congruences EᵀBE
    /// of its 3×3 blocks skip the products by E's known zeros and ones — the same numbers (up
    /// to the sign of zeros: every sum it shortens has at most two nonzero terms).
    #[inline(always)]
    pub fn tr_inertia_shaped<const K: usize>(&self, i: &Matrix6<T>) -> Matrix6<T> {
        let e = &self.e;
        let blk = |r: usize, c: usize| i.fixed_view::<3, 3>(r, c).into_owned();
        let congruence = |m: Matrix3<T>| {
            if K == ROT_GENERAL {
                return e.tr_mul(&(m * e));
            }
            // M E from E's known nonzeros, then Eᵀ on each column of the product.
            let me = mul_rot::<T, K>(&m, e);
            Matrix3::from_columns(&[
                rot_tr::<T, K>(e, &me.column(0).into_owned()),
                rot_tr::<T, K>(e, &me.column(1).into_owned()),
                rot_tr::<T, K>(e, &me.column(2).into_owned()),
            ])
        };
        let a = congruence(blk(0, 0));
        let b = congruence(blk(0, 3));
        let cc = congruence(blk(3, 3));
        let rx = skew(&self.r);
        let d = b + rx * cc;
        let tl = a + rx * b.transpose() - d * rx;
        let mut out = Matrix6::zeros();
        out.fixed_view_mut::<3, 3>(0, 0).copy_from(&tl);
        out.fixed_view_mut::<3, 3>(0, 3).copy_from(&d);
        out.fixed_view_mut::<3, 3>(3, 0).copy_from(&d.transpose());
        out.fixed_view_mut::<3, 3>(3, 3).copy_from(&cc);
        out
    }
    /// The 6×6 matrix.
    pub fn matrix(&self) -> Matrix6<T> {
        let mut x = Matrix6::zeros();
        let erx = -(self.e * skew(&self.r));
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.e);
        x.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.e);
        x.fixed_view_mut::<3, 3>(3, 0).copy_from(&erx);
        x
    }
}

/// Motion cross product m × n = [ω×ω₂; ω×v₂ + v×ω₂].
#[inline]
pub fn cross_motion<T: RealField + Copy>(m: &Vector6<T>, n: &Vector6<T>) -> Vector6<T> {
    let (w, v) = (
        m.fixed_rows::<3>(0).into_owned(),
        m.fixed_rows::<3>(3).into_owned(),
    );
    let (w2, v2) = (
        n.fixed_rows::<3>(0).into_owned(),
        n.fixed_rows::<3>(3).into_owned(),
    );
    let a = w.cross(&w2);
    let b = w.cross(&v2) + v.cross(&w2);
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

/// Force cross product m ×* f = [ω×n + v×f; ω×f].
#[inline]
pub fn cross_force<T: RealField + Copy>(m: &Vector6<T>, f: &Vector6<T>) -> Vector6<T> {
    let (w, v) = (
        m.fixed_rows::<3>(0).into_owned(),
        m.fixed_rows::<3>(3).into_owned(),
    );
    let (n, ff) = (
        f.fixed_rows::<3>(0).into_owned(),
        f.fixed_rows::<3>(3).into_owned(),
    );
    let a = w.cross(&n) + v.cross(&ff);
    let b = w.cross(&ff);
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

/// A rigid-body spatial inertia in the compact form the composite-inertia recursion uses
/// (Featherstone §2.13, Pinocchio's `Inertia`): mass m \[kg\], first moment h = m·c \[kg·m\] and
/// rotational inertia about the frame's origin Ī = I_c + m\[c\]×\[c\]×ᵀ \[kg·m²\] (symmetric); the
/// 6×6 matrix is [[Ī, \[h\]×], [\[h\]×ᵀ, m·1]]. 10 numbers instead of 36.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rbi<T: RealField + Copy> {
    /// m.
    pub m: T,
    /// h = m·c.
    pub h: Vector3<T>,
    /// Ī (about the origin).
    pub ibar: Matrix3<T>,
}

impl<T: RealField + Copy> Rbi<T> {
    /// From a body's [`Inertia`].
    pub fn of(i: &Inertia) -> Self {
        let cx = skew(&i.com);
        Self {
            m: c(i.mass),
            h: (i.com * i.mass).map(c),
            ibar: (i.inertia_com + cx * cx.transpose() * i.mass).map(c),
        }
    }
    /// I·[ω; v] = [Īω + h×v; m v − h×ω] (a force).
    #[inline]
    pub fn mul_motion(&self, m: &Vector6<T>) -> Vector6<T> {
        let w = Vector3::new(m[0], m[1], m[2]);
        let v = Vector3::new(m[3], m[4], m[5]);
        let n = self.ibar * w + self.h.cross(&v);
        let f = v * self.m - self.h.cross(&w);
        Vector6::new(n.x, n.y, n.z, f.x, f.y, f.z)
    }
    /// The 6×6 matrix.
    pub fn matrix(&self) -> Matrix6<T> {
        let hx = skew(&self.h);
        let mut out = Matrix6::zeros();
        out.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.ibar);
        out.fixed_view_mut::<3, 3>(0, 3).copy_from(&hx);
        out.fixed_view_mut::<3, 3>(3, 0).copy_from(&hx.transpose());
        out.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(Matrix3::identity() * self.m));
        out
    }
    /// I·S for S = ±e_K, a unit 6-vector (K < 3: a revolute joint about coordinate axis K,
    /// [±e_K; 0]; K ≥ 3: a prismatic joint along axis K − 3, [0; ±e_{K−3}]): one column of the
    /// 6×6 inertia, [`Self::mul_motion`]'s numbers (up to the sign of zeros) without its
    /// products by 0. With I = [[Ī, h×], [h×ᵀ, m]]: K < 3 gives [Ī e_K; −h × e_K], K ≥ 3 gives
    /// [h × e_k; m e_k].
    #[inline]
    pub fn mul_axis<const K: usize>(&self, positive: bool) -> Vector6<T> {
        let (z, h) = (T::zero(), &self.h);
        // h × e_k for k = K mod 3.
        let hx = match K % 3 {
            0 => Vector3::new(z, h.z, -h.y),
            1 => Vector3::new(-h.z, z, h.x),
            _ => Vector3::new(h.y, -h.x, z),
        };
        let (n, f) = if K < 3 {
            (self.ibar.column(K).into_owned(), -hx)
        } else {
            let mut f = Vector3::zeros();
            f[K - 3] = self.m;
            (hx, f)
        };
        let v = Vector6::new(n.x, n.y, n.z, f.x, f.y, f.z);
        if positive {
            v
        } else {
            -v
        }
    }
    /// self += o.
    #[inline]
    pub fn add_assign(&mut self, o: &Self) {
        self.m += o.m;
        self.h += o.h;
        self.ibar += o.ibar;
    }
}

/// What is known of a transform's rotation E from the model alone: [`ROT_GENERAL`], or
/// [`ROT_IDENTITY`] (a prismatic joint whose X_tree does not rotate), or K < 3: a rotation about
/// e_K (a revolute joint about ±e_K whose X_tree does not rotate: row and column K of E are e_K,
/// the other four entries the plane's). [`Xform::tr_force_shaped`], [`Xform::motion_shaped`],
/// [`Xform::tr_inertia_shaped`] and [`Xform::tr_rbi_shaped`] skip the products by the known
/// zeros and ones (the first three with the dense products' numbers).
pub const ROT_GENERAL: usize = 3;
/// See [`ROT_GENERAL`].
pub const ROT_IDENTITY: usize = 4;

/// The compact inertia of [`Xform::tr_rbi`]'s formula from R = EᵀĪE (`rot(a, b)`, read for
/// a ≤ b only: the upper triangle, mirrored), h' = Eᵀh, r and m.
#[inline(always)]
fn shifted_rbi<T: RealField + Copy>(
    rot: impl Fn(usize, usize) -> T,
    hp: &Vector3<T>,
    r: &Vector3<T>,
    m: T,
) -> Rbi<T> {
    let diag = (r.dot(hp) * c::<T>(2.0)) + r.dot(r) * m;
    let mut ibar = Matrix3::zeros();
    for a in 0..3 {
        for b in a..3 {
            let mut v = rot(a, b) - (hp[a] * r[b] + r[a] * hp[b] + r[a] * r[b] * m);
            if a == b {
                v += diag;
            }
            ibar[(a, b)] = v;
            ibar[(b, a)] = v;
        }
    }
    Rbi {
        m,
        h: hp + r * m,
        ibar,
    }
}

/// M E for a rotation of shape K < 3 or [`ROT_IDENTITY`] ([`ROT_GENERAL`]): column K of E is
/// e_K, the other two columns have their nonzeros in rows i, j = K + 1, K + 2 (mod 3).
#[inline(always)]
fn mul_rot<T: RealField + Copy, const K: usize>(m: &Matrix3<T>, e: &Matrix3<T>) -> Matrix3<T> {
    if K == ROT_IDENTITY {
        return *m;
    }
    let (i, j) = ((K + 1) % 3, (K + 2) % 3);
    let (mi, mj) = (m.column(i).into_owned(), m.column(j).into_owned());
    let mut out = *m;
    out.set_column(i, &(mi * e[(i, i)] + mj * e[(j, i)]));
    out.set_column(j, &(mi * e[(i, j)] + mj * e[(j, j)]));
    out
}

/// E v for a rotation of shape K ([`ROT_GENERAL`]).
#[inline(always)]
fn rot_mul<T: RealField + Copy, const K: usize>(e: &Matrix3<T>, v: &Vector3<T>) -> Vector3<T> {
    match K {
        ROT_IDENTITY => *v,
        0..=2 => {
            let (i, j) = ((K + 1) % 3, (K + 2) % 3);
            let mut out = *v;
            out[i] = e[(i, i)] * v[i] + e[(i, j)] * v[j];
            out[j] = e[(j, i)] * v[i] + e[(j, j)] * v[j];
            out
        }
        _ => e * v,
    }
}

/// Eᵀv for a rotation of shape K ([`ROT_GENERAL`]).
#[inline(always)]
fn rot_tr<T: RealField + Copy, const K: usize>(e: &Matrix3<T>, v: &Vector3<T>) -> Vector3<T> {
    match K {
        ROT_IDENTITY => *v,
        0..=2 => {
            let (i, j) = ((K + 1) % 3, (K + 2) % 3);
            let mut out = *v;
            out[i] = e[(i, i)] * v[i] + e[(j, i)] * v[j];
            out[j] = e[(i, j)] * v[i] + e[(j, j)] * v[j];
            out
        }
        _ => e.tr_mul(v),
    }
}

/// Calls `$f::<K>` for the run-time rotation shape `$shape` ([`ROT_GENERAL`]: the dense form).
macro_rules! by_shape {
    ($shape:expr, $x:ident . $f:ident ($($arg:expr),*), $dense:ident) => {
        match $shape {
            0 => $x.$f::<0>($($arg),*),
            1 => $x.$f::<1>($($arg),*),
            2 => $x.$f::<2>($($arg),*),
            ROT_IDENTITY => $x.$f::<ROT_IDENTITY>($($arg),*),
            _ => $x.$dense($($arg),*),
        }
    };
}

impl<T: RealField + Copy> Xform<T> {
    /// [`Self::tr_force`] for a rotation of run-time shape `shape` (`Data::rot_shape`).
    #[inline(always)]
    pub fn tr_force_by(&self, shape: usize, f: &Vector6<T>) -> Vector6<T> {
        by_shape!(shape, self.tr_force_shaped(f), tr_force)
    }
    /// [`Self::motion`] for a rotation of run-time shape `shape`.
    #[inline(always)]
    pub fn motion_by(&self, shape: usize, m: &Vector6<T>) -> Vector6<T> {
        by_shape!(shape, self.motion_shaped(m), motion)
    }
    /// [`Self::tr_inertia`] for a rotation of run-time shape `shape`.
    #[inline(always)]
    pub fn tr_inertia_by(&self, shape: usize, i: &Matrix6<T>) -> Matrix6<T> {
        by_shape!(shape, self.tr_inertia_shaped(i), tr_inertia)
    }
    /// [`Self::tr_rbi_symmetric`] for a rotation of run-time shape `shape`.
    #[inline(always)]
    pub fn tr_rbi_by(&self, shape: usize, i: &Rbi<T>) -> Rbi<T> {
        by_shape!(shape, self.tr_rbi_shaped(i), tr_rbi_symmetric)
    }
    /// [`Self::tr_force`] for a rotation of shape K ([`ROT_GENERAL`]; the numbers of the dense
    /// product up to the sign of zeros when E has that shape).
    #[inline(always)]
    pub fn tr_force_shaped<const K: usize>(&self, f: &Vector6<T>) -> Vector6<T> {
        let ff = rot_tr::<T, K>(&self.e, &f.fixed_rows::<3>(3).into_owned());
        let n = rot_tr::<T, K>(&self.e, &f.fixed_rows::<3>(0).into_owned()) + self.r.cross(&ff);
        Vector6::new(n.x, n.y, n.z, ff.x, ff.y, ff.z)
    }
    /// [`Self::tr_rbi_symmetric`] for a rotation of shape K < 3 or [`ROT_IDENTITY`] (for
    /// [`ROT_GENERAL`] it is `tr_rbi_symmetric`): EᵀĪE as Eᵀ applied to the rows of EᵀĪ.
    #[inline(always)]
    pub fn tr_rbi_shaped<const K: usize>(&self, i: &Rbi<T>) -> Rbi<T> {
        if K == ROT_GENERAL {
            return self.tr_rbi_symmetric(i);
        }
        let (e, r, m) = (&self.e, &self.r, i.m);
        let hp = rot_tr::<T, K>(e, &i.h);
        // B = EᵀĪ column by column; EᵀĪE = (EᵀBᵀ)ᵀ = EᵀBᵀ (symmetric): Eᵀ on B's rows.
        let b = Matrix3::from_columns(&[
            rot_tr::<T, K>(e, &i.ibar.column(0).into_owned()),
            rot_tr::<T, K>(e, &i.ibar.column(1).into_owned()),
            rot_tr::<T, K>(e, &i.ibar.column(2).into_owned()),
        ]);
        let rot = Matrix3::from_columns(&[
            rot_tr::<T, K>(e, &b.row(0).transpose()),
            rot_tr::<T, K>(e, &b.row(1).transpose()),
            rot_tr::<T, K>(e, &b.row(2).transpose()),
        ]);
        shifted_rbi(|a, b| rot[(a, b)], &hp, r, m)
    }
    /// [`Self::tr_rbi`] with Ī's symmetry used: its upper triangle computed and mirrored
    /// (about 50 multiply-adds fewer; the lower triangle then equals the upper bit for bit,
    /// where `tr_rbi` rounds the two separately).
    #[inline]
    pub fn tr_rbi_symmetric(&self, i: &Rbi<T>) -> Rbi<T> {
        let (e, r, m) = (&self.e, &self.r, i.m);
        let hp = e.tr_mul(&i.h);
        let y = i.ibar * e;
        // (EᵀĪE)_ab = Σ_k E_ka (ĪE)_kb.
        let rot = |a: usize, b: usize| {
            e[(0, a)] * y[(0, b)] + e[(1, a)] * y[(1, b)] + e[(2, a)] * y[(2, b)]
        };
        shifted_rbi(rot, &hp, r, m)
    }
    /// Xᵀ I X for a rigid-body inertia (B → A coordinates), in compact form: with h' = Eᵀh,
    ///   h_A = h' + m r,  Ī_A = EᵀĪE − (h' rᵀ + r h'ᵀ) − m r rᵀ + (2 r·h' + m r·r)·1,
    /// i.e. EᵀĪE − \[r\]×\[h'\]× − \[h' + m r\]×\[r\]× written out (a×b× = b aᵀ − (a·b)1). About 75
    /// multiply-adds instead of [`Self::tr_inertia`]'s 250.
    #[inline]
    pub fn tr_rbi(&self, i: &Rbi<T>) -> Rbi<T> {
        let (e, r, m) = (&self.e, &self.r, i.m);
        let hp = e.tr_mul(&i.h);
        let rot = e.tr_mul(&(i.ibar * e));
        let diag = (r.dot(&hp) * c::<T>(2.0)) + r.dot(r) * m;
        let mut ibar = rot;
        for a in 0..3 {
            for b in 0..3 {
                ibar[(a, b)] -= hp[a] * r[b] + r[a] * hp[b] + r[a] * r[b] * m;
            }
            ibar[(a, a)] += diag;
        }
        Rbi {
            m,
            h: hp + r * m,
            ibar,
        }
    }
}

/// A rigid body's spatial inertia in its own frame: mass m \[kg\], centre of mass c \[m\] and
/// rotational inertia about the centre of mass I_c [kg·m²].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    /// Mass.
    pub mass: f64,
    /// Centre of mass in the body frame.
    pub com: Vector3<f64>,
    /// Rotational inertia about the centre of mass, body axes.
    pub inertia_com: Matrix3<f64>,
}

impl Inertia {
    /// No mass.
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia_com: Matrix3::zeros(),
        }
    }
    /// This inertia expressed in a parent frame where this body's frame sits at `p` with axes R.
    pub fn transformed(&self, rot: &Matrix3<f64>, p: &Vector3<f64>) -> Self {
        Self {
            mass: self.mass,
            com: p + rot * self.com,
            inertia_com: rot * self.inertia_com * rot.transpose(),
        }
    }
    /// The sum of two inertias in the same frame (parallel-axis theorem).
    pub fn add(&self, o: &Self) -> Self {
        let m = self.mass + o.mass;
        if m == 0.0 {
            return Self::zero();
        }
        let com = (self.com * self.mass + o.com * o.mass) / m;
        let shift = |i: &Self| {
            let d = i.com - com;
            i.inertia_com + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * i.mass
        };
        Self {
            mass: m,
            com,
            inertia_com: shift(self) + shift(o),
        }
    }
    /// The 6×6 spatial inertia [[I_c + m[c]×[c]×ᵀ, m[c]×], [m[c]×ᵀ, m·1]].
    pub fn matrix<T: RealField + Copy>(&self) -> Matrix6<T> {
        let cx = skew(&self.com);
        let mut out = Matrix6::<f64>::zeros();
        out.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(self.inertia_com + cx * cx.transpose() * self.mass));
        out.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(cx * self.mass));
        out.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(cx.transpose() * self.mass));
        out.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(Matrix3::identity() * self.mass));
        out.map(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_compact_inertia_transform_equals_the_product_with_the_transform_matrix() {
        for k in 0..20 {
            let t = k as f64;
            let axis = Vector3::new(t.cos(), (0.7 * t).sin(), 0.3 - 0.05 * t).normalize();
            let x = Xform {
                e: axis_angle(&axis, 1.1 * t - 2.0),
                r: Vector3::new(-0.4 * t.sin(), 0.1 * t, 0.3 * (1.5 * t).cos()),
            };
            let a = Matrix3::from_fn(|i, j| ((i * 5 + j * 2) as f64 + t).cos());
            let body = Inertia {
                mass: 0.5 + 0.3 * t,
                com: Vector3::new(0.1 * t.sin(), -0.2, 0.05 * t),
                inertia_com: a * a.transpose() + Matrix3::identity() * 0.1,
            };
            let rbi = Rbi::<f64>::of(&body);
            assert!((rbi.matrix() - body.matrix::<f64>()).amax() < 1e-14);
            let xm = x.matrix();
            let exact = xm.transpose() * body.matrix::<f64>() * xm;
            for (name, fast) in [
                ("tr_rbi", x.tr_rbi(&rbi)),
                ("tr_rbi_symmetric", x.tr_rbi_symmetric(&rbi)),
            ] {
                let fast = fast.matrix();
                assert!(
                    (fast - exact).amax() < 1e-12 * exact.amax(),
                    "{name}, case {k}: {}",
                    (fast - exact).amax()
                );
            }
            let sym = x.tr_rbi_symmetric(&rbi).ibar;
            assert_eq!(sym, sym.transpose(), "case {k}");
            let m = Vector6::from_fn(|i, _| (i as f64 + t).sin());
            assert!((rbi.mul_motion(&m) - body.matrix::<f64>() * m).amax() < 1e-13);
        }
    }

    #[test]
    fn shaped_transforms_equal_the_dense_ones() {
        // A rotation of each shape: about e_0, e_1, e_2 (as `update_transforms` makes it from an
        // unrotated X_tree: c = 1 − (1 − cos q), exact zeros off the plane) and the identity.
        let a = Matrix3::from_fn(|i, j| ((i * 5 + j * 2) as f64).cos());
        let body = Inertia {
            mass: 1.3,
            com: Vector3::new(0.2, -0.1, 0.07),
            inertia_com: a * a.transpose() + Matrix3::identity() * 0.1,
        };
        let rbi = Rbi::<f64>::of(&body);
        let f = Vector6::from_fn(|i, _| (1.7 * i as f64).sin());
        let r = Vector3::new(0.3, -0.2, 0.5);
        for q in [0.4, -2.1] {
            let (s, cc) = (f64::sin(q), 1.0 - (1.0 - f64::cos(q)));
            let plane = |k: usize| {
                let (i, j) = ((k + 1) % 3, (k + 2) % 3);
                let mut e = Matrix3::identity();
                e[(i, i)] = cc;
                e[(i, j)] = s;
                e[(j, i)] = -s;
                e[(j, j)] = cc;
                Xform { e, r }
            };
            let id = Xform {
                e: Matrix3::identity(),
                r,
            };
            let big = Matrix6::from_fn(|i, j| ((i * 7 + j * 3) as f64).sin());
            let big = big * big.transpose() + Matrix6::identity();
            for (k, x) in [
                (0, plane(0)),
                (1, plane(1)),
                (2, plane(2)),
                (ROT_IDENTITY, id),
            ] {
                let (mo, ia, tf, ti) = (
                    x.motion_by(k, &f),
                    x.tr_inertia_by(k, &big),
                    x.tr_force_by(k, &f),
                    x.tr_rbi_by(k, &rbi),
                );
                // The same numbers as the dense products (== ignores the sign of zeros).
                assert_eq!(mo, x.motion(&f), "shape {k}, q {q}");
                assert_eq!(ia, x.tr_inertia(&big), "shape {k}, q {q}");
                assert_eq!(tf, x.tr_force(&f), "shape {k}, q {q}");
                let dense = x.tr_rbi(&rbi);
                assert_eq!(ti.h, dense.h, "shape {k}");
                assert!((ti.ibar - dense.ibar).amax() < 1e-15, "shape {k}");
                assert_eq!(ti.ibar, ti.ibar.transpose());
            }
        }
    }

    #[test]
    fn the_inertia_times_a_unit_motion_axis_is_the_full_product() {
        let a = Matrix3::from_fn(|i, j| ((i * 5 + j * 2) as f64).cos());
        let body = Inertia {
            mass: 1.7,
            com: Vector3::new(0.1, -0.2, 0.05),
            inertia_com: a * a.transpose() + Matrix3::identity() * 0.1,
        };
        let rbi = Rbi::<f64>::of(&body);
        for positive in [true, false] {
            let sign = if positive { 1.0 } else { -1.0 };
            let got = [
                rbi.mul_axis::<0>(positive),
                rbi.mul_axis::<1>(positive),
                rbi.mul_axis::<2>(positive),
                rbi.mul_axis::<3>(positive),
                rbi.mul_axis::<4>(positive),
                rbi.mul_axis::<5>(positive),
            ];
            for (k, g) in got.iter().enumerate() {
                let mut s = Vector6::zeros();
                s[k] = sign;
                // The same numbers as the general product (zeros' signs aside: == ignores them).
                assert_eq!(*g, rbi.mul_motion(&s), "axis {k}, {positive}");
            }
        }
    }

    #[test]
    fn tr_inertia_equals_the_product_with_the_transform_matrix() {
        for k in 0..20 {
            let t = k as f64;
            let axis = Vector3::new(t.sin(), (1.3 * t).cos(), 0.4 + 0.1 * t).normalize();
            let x = Xform {
                e: axis_angle(&axis, 0.7 * t - 3.0),
                r: Vector3::new(0.3 * t.cos(), -0.2 * t, 0.5 * (2.0 * t).sin()),
            };
            let a = Matrix6::from_fn(|i, j| ((i * 7 + j * 3) as f64 + t).sin());
            let i = a * a.transpose() + Matrix6::identity();
            let xm = x.matrix();
            let exact = xm.transpose() * i * xm;
            let fast = x.tr_inertia(&i);
            assert!(
                (fast - exact).amax() < 1e-12 * exact.amax(),
                "case {k}: {}",
                (fast - exact).amax()
            );
        }
    }
}
