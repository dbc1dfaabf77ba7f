//! A kle3 plugin with a parametric shape model, offered as an importance measure (the Fisher
//! information) and as a learner (Bayesian least squares on the same features).
//!
//! Model: y(s) = θᵀφ(s) + ε, ε ~ 𝒩(0, σ²), with the Fourier features
//! φ(s) = (1, sin(2πk s/L), cos(2πk s/L))_{k=1..K} of one coordinate s (period L).
//! Fisher information after n measurements: I = σ⁻² Σᵢ φ(sᵢ)φ(sᵢ)ᵀ (+ a prior I₀ = λ·1).
//! Importance: the expected information a measurement at s would add, the D-optimal gain
//! p̃(s) = ln(1 + σ⁻² φ(s)ᵀ I⁻¹ φ(s)) — large where the model is uncertain. The parameters θ are
//! re-estimated from the measurements by (regularised) least squares, θ = I⁻¹ σ⁻² Σ φ(sᵢ) yᵢ.
//!
//! The learner `fourier_regression` is the same model as a [`Learner`]: the posterior mean
//! θᵀφ(s), the posterior variance φᵀI⁻¹φ of the function (y's units squared), and as novelty the
//! posterior-to-prior variance ratio φᵀI⁻¹φ / (φᵀI₀⁻¹φ) ∈ (0, 1] — 1 where nothing was measured,
//! like the GP's δ in units of its signal variance. It keeps every observation (a parametric
//! model has no budget to manage), so the exported data set is everything it saw.

use kle3_core::plugin::{FromParams, PluginMeasure};
use kle3_core::{Learner, LearnerError, Matrix, Observed, Prediction, Vector};
use serde::Deserialize;

/// Parameters.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Params {
    /// Harmonics K. Default 3.
    pub harmonics: usize,
    /// Period L of the features [units of s]. Default 2.
    pub period: f64,
    /// Measurement noise variance σ². Default 1e-4.
    pub noise_variance: f64,
    /// Prior information λ. Default 1e-3.
    pub prior: f64,
    /// Which sample coordinate is s (and which learner-input coordinate). Default 0.
    pub component: usize,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            harmonics: 3,
            period: 2.0,
            noise_variance: 1e-4,
            prior: 1e-3,
            component: 0,
        }
    }
}

/// The Fourier-feature model with its Fisher information I, I⁻¹ and the estimate θ.
#[derive(Debug, Clone)]
pub struct FourierModel {
    p: Params,
    info: Matrix,
    info_inv: Matrix,
    rhs: Vector,
    theta: Vector,
}

impl FourierModel {
    fn features(&self, s: f64) -> Vector {
        let k = self.p.harmonics;
        let mut f = Vector::zeros(2 * k + 1);
        f[0] = 1.0;
        for h in 1..=k {
            let w = 2.0 * std::f64::consts::PI * h as f64 * s / self.p.period;
            f[2 * h - 1] = w.sin();
            f[2 * h] = w.cos();
        }
        f
    }
    /// The current parameter estimate θ.
    pub fn theta(&self) -> &Vector {
        &self.theta
    }
    /// The model's prediction at s.
    pub fn predict(&self, s: f64) -> f64 {
        self.theta.dot(&self.features(s))
    }
    /// φ(s)ᵀ I⁻¹ φ(s): the posterior variance of θᵀφ(s) \[y²\].
    pub fn variance(&self, s: f64) -> f64 {
        let f = self.features(s);
        f.dot(&(&self.info_inv * &f))
    }
    /// The coordinate s of a sample or learner input.
    fn coordinate(&self, z: &Vector) -> f64 {
        z[self.p.component.min(z.len().saturating_sub(1))]
    }
    /// Adds a measurement y at s: I += σ⁻²φφᵀ, then I⁻¹ and θ = I⁻¹ σ⁻² Σ φᵢyᵢ from a Cholesky
    /// factor of I (O(n³) with n = 2K + 1 ≤ 101; a Sherman–Morrison update of I⁻¹ loses digits
    /// when the prior is weak — measured 3e-6 error in θ at λ = 1e-8).
    pub fn observe(&mut self, s: f64, y: f64) {
        let f = self.features(s);
        let w = 1.0 / self.p.noise_variance;
        self.info += &f * f.transpose() * w;
        self.rhs += &f * (y * w);
        if let Some(c) = self.info.clone().cholesky() {
            self.theta = c.solve(&self.rhs);
            self.info_inv = c.inverse();
        }
    }
}

impl FromParams for FourierModel {
    fn from_params(v: &serde_json::Value) -> Result<Self, String> {
        let p: Params = kle3_core::plugin::params_as(v)?;
        if p.harmonics == 0 || p.harmonics > 50 {
            return Err(format!("harmonics = {}: expected 1..=50", p.harmonics));
        }
        for (n, x) in [
            ("period", p.period),
            ("noise_variance", p.noise_variance),
            ("prior", p.prior),
        ] {
            if !(x.is_finite() && x > 0.0) {
                return Err(format!("{n} = {x}: expected a finite value > 0"));
            }
        }
        let n = 2 * p.harmonics + 1;
        let info = Matrix::identity(n, n) * p.prior;
        Ok(Self {
            info_inv: Matrix::identity(n, n) / p.prior,
            info,
            rhs: Vector::zeros(n),
            theta: Vector::zeros(n),
            p,
        })
    }
}

/// The measure: p̃(s) = ln(1 + σ⁻² φ(s)ᵀ I⁻¹ φ(s)), the D-optimal information gain.
#[derive(Debug, Clone)]
pub struct FisherInformation(pub FourierModel);

impl FisherInformation {
    /// The current parameter estimate θ.
    pub fn theta(&self) -> &Vector {
        self.0.theta()
    }
}

impl FromParams for FisherInformation {
    fn from_params(v: &serde_json::Value) -> Result<Self, String> {
        FourierModel::from_params(v).map(Self)
    }
}

impl PluginMeasure for FisherInformation {
    fn evaluate(&self, samples: &[Vector], out: &mut [f64]) {
        for (s, o) in samples.iter().zip(out.iter_mut()) {
            let m = &self.0;
            *o = (1.0 + m.variance(m.coordinate(s)) / m.p.noise_variance).ln();
        }
    }
    fn observe(&mut self, z: &Vector, y: &Vector) {
        let s = self.0.coordinate(z);
        self.0.observe(s, y[0]);
    }
}

/// The learner: Bayesian least squares on the Fourier features of one input coordinate.
#[derive(Debug, Clone)]
pub struct FourierRegression {
    model: FourierModel,
    inputs: Vec<Vector>,
    targets: Vec<Vector>,
}

impl FourierRegression {
    /// The model (θ, I⁻¹).
    pub fn model(&self) -> &FourierModel {
        &self.model
    }
}

impl FromParams for FourierRegression {
    fn from_params(v: &serde_json::Value) -> Result<Self, String> {
        let model = FourierModel::from_params(v)?;
        if model.p.component != 0 {
            return Err(format!(
                "component = {}: the learner takes one input (list it in [learner] inputs); expected 0",
                model.p.component
            ));
        }
        Ok(Self {
            model,
            inputs: Vec::new(),
            targets: Vec::new(),
        })
    }
}

impl Learner for FourierRegression {
    fn input_dim(&self) -> usize {
        1
    }
    fn output_dim(&self) -> usize {
        1
    }
    fn observe(&mut self, z: &Vector, y: &Vector) -> Result<Observed, LearnerError> {
        kle3_core::learner::check_observation(z, y, 1, 1)?;
        self.model.observe(z[0], y[0]);
        self.inputs.push(z.clone());
        self.targets.push(y.clone());
        Ok(Observed::Added)
    }
    fn predict(&self, z: &Vector) -> Prediction {
        Prediction {
            mean: Vector::from_element(1, self.model.predict(z[0])),
            variance: Vector::from_element(1, self.model.variance(z[0])),
        }
    }
    fn novelty(&self, z: &Vector) -> f64 {
        // Prior variance φᵀI₀⁻¹φ = ‖φ‖²/λ.
        let prior = self.model.features(z[0]).norm_squared() / self.model.p.prior;
        (self.model.variance(z[0]) / prior).clamp(0.0, 1.0)
    }
    fn stored(&self) -> (Vec<Vector>, Vec<Vector>) {
        (self.inputs.clone(), self.targets.clone())
    }
}

kle3_core::export_plugin!(
    name = "fisher_information",
    measures = [(
        "fisher_information",
        "harmonics, period, noise_variance, prior, component",
        FisherInformation
    )],
    learners = [(
        "fourier_regression",
        "Bayesian least squares on Fourier features: harmonics, period, noise_variance, prior",
        FourierRegression
    )],
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn information_gain_falls_where_measured_and_parameters_are_recovered() {
        let mut m =
            FisherInformation::from_params(&serde_json::json!({"harmonics": 2, "period": 2.0}))
                .unwrap();
        let s = |v: f64| Vector::from_element(1, v);
        let mut before = [0.0; 2];
        m.evaluate(&[s(0.3), s(-0.7)], &mut before);
        for i in 0..40 {
            let x = 0.3 + 0.001 * i as f64;
            m.observe(
                &s(x),
                &Vector::from_element(1, 0.2 + 0.5 * (std::f64::consts::PI * x).sin()),
            );
        }
        let mut after = [0.0; 2];
        m.evaluate(&[s(0.3), s(-0.7)], &mut after);
        assert!(
            after[0] < before[0],
            "information gain falls where measured"
        );
        assert!(after[0] < after[1], "…and stays higher elsewhere");
        // Spread measurements recover θ of y = 0.2 + 0.5 sin(π s).
        let mut m2 = FisherInformation::from_params(
            &serde_json::json!({"harmonics": 2, "period": 2.0, "prior": 1e-6}),
        )
        .unwrap();
        for i in 0..50 {
            let x = -1.0 + 2.0 * i as f64 / 50.0;
            m2.observe(
                &s(x),
                &Vector::from_element(1, 0.2 + 0.5 * (std::f64::consts::PI * x).sin()),
            );
        }
        assert!(
            (m2.theta()[0] - 0.2).abs() < 1e-6 && (m2.theta()[1] - 0.5).abs() < 1e-6,
            "θ = {}",
            m2.theta()
        );
    }

    #[test]
    fn fourier_learner_is_exact_least_squares_and_its_novelty_falls_where_it_measured() {
        let mut l = FourierRegression::from_params(
            &serde_json::json!({"harmonics": 2, "period": 2.0, "prior": 1e-8, "noise_variance": 1e-4}),
        )
        .unwrap();
        let s = |v: f64| Vector::from_element(1, v);
        assert!((l.novelty(&s(0.4)) - 1.0).abs() < 1e-12, "prior: novelty 1");
        // Closed form: θ = (ΦᵀΦ + σ²λ)⁻¹Φᵀy over 30 noisy points.
        let xs: Vec<f64> = (0..30).map(|i| -1.0 + 2.0 * i as f64 / 30.0).collect();
        let ys: Vec<f64> = xs
            .iter()
            .enumerate()
            .map(|(i, x)| {
                0.1 - 0.3 * (std::f64::consts::PI * x).cos() + 1e-3 * ((i * 7 % 5) as f64 - 2.0)
            })
            .collect();
        for (x, y) in xs.iter().zip(&ys) {
            assert_eq!(l.observe(&s(*x), &s(*y)).unwrap(), Observed::Added);
        }
        let phi = Matrix::from_fn(30, 5, |i, j| l.model().features(xs[i])[j]);
        let a = phi.transpose() * &phi + Matrix::identity(5, 5) * (1e-4 * 1e-8);
        let theta = a
            .lu()
            .solve(&(phi.transpose() * Vector::from_vec(ys.clone())))
            .unwrap();
        assert!(
            (l.model().theta() - &theta).amax() < 1e-9,
            "{} vs {theta}",
            l.model().theta()
        );
        let p = l.predict(&s(0.25));
        assert!((p.mean[0] - theta.dot(&l.model().features(0.25))).abs() < 1e-12);
        assert!(p.variance[0] > 0.0 && p.variance[0] < 1e-4);
        assert!(
            l.novelty(&s(0.25)) < 1e-3,
            "measured everywhere: low novelty"
        );
        assert_eq!(l.stored().0.len(), 30);
        assert!(l.observe(&s(f64::NAN), &s(0.0)).is_err());
        assert_eq!(
            l.stored().0.len(),
            30,
            "a refused observation is not stored"
        );
    }
}
