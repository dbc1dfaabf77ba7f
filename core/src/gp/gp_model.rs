//! A planning model from a learned GP: the GP predicts some state rates from some states and
//! controls; the rest of ẋ is kinematic (q̇ = v for a mechanical plant).

use super::kernel::Rbf;
use super::sparse_gp::SparseGp;
use crate::explore::Component;
use crate::learner::Learner;
use crate::linalg::{Matrix, Vector};
use crate::plant::{Bounds, Dims, Plant};

/// Where ẋᵢ comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rate {
    /// Output o of the GP.
    Gp(usize),
    /// State j (a position's rate is its velocity).
    State(usize),
}

/// ẋᵢ = GP mean output o at z = (chosen states and controls), or ẋᵢ = x_j: exact Jacobians
/// from the kernel's derivatives (∂m/∂z = Σᵢ αᵢ ∂k(z, zᵢ)/∂z) and the identity rows.
#[derive(Debug, Clone)]
pub struct GpModel {
    gp: SparseGp<Rbf>,
    inputs: Vec<Component>,
    rates: Vec<Rate>,
    dims: Dims,
    bounds: Bounds,
}

impl GpModel {
    /// From a GP over `inputs` (length D = the GP's input dimension) and the source of each
    /// state rate (length nx; GP outputs < the GP's output dimension).
    pub fn new(
        gp: SparseGp<Rbf>,
        inputs: Vec<Component>,
        rates: Vec<Rate>,
        dims: Dims,
        bounds: Bounds,
    ) -> Result<Self, String> {
        if inputs.len() != gp.input_dim() {
            return Err(format!(
                "{} inputs named for a GP of {} inputs",
                inputs.len(),
                gp.input_dim()
            ));
        }
        if rates.len() != dims.nx {
            return Err(format!("{} rates for {} states", rates.len(), dims.nx));
        }
        for r in &rates {
            match *r {
                Rate::Gp(o) if o >= gp.output_dim() => {
                    return Err(format!("GP output {o} of {}", gp.output_dim()))
                }
                Rate::State(j) if j >= dims.nx => return Err(format!("state {j} of {}", dims.nx)),
                _ => {}
            }
        }
        Ok(Self {
            gp,
            inputs,
            rates,
            dims,
            bounds,
        })
    }

    fn z(&self, x: &Vector, u: &Vector) -> Vector {
        Vector::from_iterator(
            self.inputs.len(),
            self.inputs.iter().map(|c| match *c {
                Component::State(i) => x[i],
                Component::Control(i) => u[i],
            }),
        )
    }

    /// The GP.
    pub fn gp(&self) -> &SparseGp<Rbf> {
        &self.gp
    }
}

impl Plant for GpModel {
    fn dims(&self) -> &Dims {
        &self.dims
    }
    fn control_bounds(&self) -> &Bounds {
        &self.bounds
    }
    fn dynamics(&self, x: &Vector, u: &Vector, xdot: &mut Vector) {
        let mean = self.gp.predict(&self.z(x, u)).mean;
        for (i, r) in self.rates.iter().enumerate() {
            xdot[i] = match *r {
                Rate::Gp(o) => mean[o],
                Rate::State(j) => x[j],
            };
        }
    }
    fn jacobians(&self, x: &Vector, u: &Vector, fx: &mut Matrix, fu: &mut Matrix) {
        let mut jac = Matrix::zeros(self.gp.output_dim(), self.inputs.len());
        self.gp.mean_jacobian(&self.z(x, u), &mut jac);
        fx.fill(0.0);
        fu.fill(0.0);
        for (i, r) in self.rates.iter().enumerate() {
            match *r {
                Rate::State(j) => fx[(i, j)] = 1.0,
                Rate::Gp(o) => {
                    for (k, c) in self.inputs.iter().enumerate() {
                        match *c {
                            Component::State(s) => fx[(i, s)] += jac[(o, k)],
                            Component::Control(s) => fu[(i, s)] += jac[(o, k)],
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::gp_file::GpFile;
    use super::*;
    use crate::jacobian::central_difference_jacobians;

    fn model() -> GpModel {
        // x = (q, v), u: the GP learns v̇ from (v, q, u) on a pendulum-like law; q̇ = v.
        let mut gp = SparseGp::new(
            Rbf::new(Vector::from_vec(vec![0.7, 1.3, 0.9]), 2.0).unwrap(),
            1e-4,
            25,
            1,
        )
        .unwrap();
        for k in 0..25 {
            let a = k as f64 * 0.61;
            let z = Vector::from_vec(vec![a.sin() * 1.5, (0.7 * a).cos(), (1.9 * a).sin()]);
            let y = -(z[1]).sin() - 0.3 * z[0] + z[2];
            gp.add(&z, &Vector::from_element(1, y)).unwrap();
        }
        let dims = Dims::named(["q", "v"], ["u"]).second_order(1);
        GpModel::new(
            gp,
            vec![
                Component::State(1),
                Component::State(0),
                Component::Control(0),
            ],
            vec![Rate::State(1), Rate::Gp(0)],
            dims,
            Bounds::unbounded(1),
        )
        .unwrap()
    }

    #[test]
    fn the_gp_model_jacobians_match_finite_differences() {
        let m = model();
        for (q, v, u) in [(0.3, -0.2, 0.5), (-1.1, 0.8, -0.4), (2.0, 0.1, 0.0)] {
            let x = Vector::from_vec(vec![q, v]);
            let uu = Vector::from_element(1, u);
            let (mut fx, mut fu) = (Matrix::zeros(2, 2), Matrix::zeros(2, 1));
            m.jacobians(&x, &uu, &mut fx, &mut fu);
            let (mut gx, mut gu) = (Matrix::zeros(2, 2), Matrix::zeros(2, 1));
            central_difference_jacobians(&m, &x, &uu, &mut gx, &mut gu);
            let err = (&fx - &gx).amax().max((&fu - &gu).amax());
            assert!(
                err < 1e-6 * (1.0 + fx.amax()),
                "at ({q}, {v}, {u}): {err:e}\n{fx}{gx}"
            );
            assert_eq!(fx[(0, 1)], 1.0);
        }
    }

    #[test]
    fn a_saved_gp_predicts_what_it_predicted_before() {
        let m = model();
        let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let f = GpFile::of(m.gp(), &names(&["v", "q", "u"]), &names(&["v_rate"]));
        let text = serde_json::to_string(&f).unwrap();
        let back: GpFile = serde_json::from_str(&text).unwrap();
        let gp = back.to_gp().unwrap();
        for k in 0..10 {
            let z = Vector::from_vec(vec![k as f64 * 0.3 - 1.0, 0.5, -0.2 * k as f64]);
            let (a, b) = (m.gp().predict(&z).mean[0], gp.predict(&z).mean[0]);
            assert!((a - b).abs() < 1e-9 * (1.0 + a.abs()), "{a} vs {b}");
        }
    }
}
