//! A kle3 measure plugin: importance from the Fisher information of a parametric shape model.
//!
//! Model: y(s) = θᵀφ(s) + ε, ε ~ 𝒩(0, σ²), with the Fourier features
//! φ(s) = (1, sin(2πk s/L), cos(2πk s/L))_{k=1..K} of one coordinate s (period L).
//! Fisher information after n measurements: I = σ⁻² Σᵢ φ(sᵢ)φ(sᵢ)ᵀ (+ a prior I₀ = λ·1).
//! Importance: the expected information a measurement at s would add, the D-optimal gain
//! p̃(s) = ln(1 + σ⁻² φ(s)ᵀ I⁻¹ φ(s)) — large where the model is uncertain. The parameters θ are
//! re-estimated from the measurements by (regularised) least squares, θ = I⁻¹ σ⁻² Σ φ(sᵢ) yᵢ.

use kle3_core::plugin::{FromParams, PluginMeasure};
use kle3_core::{Matrix, Vector};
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

/// The measure.
#[derive(Debug, Clone)]
pub struct FisherInformation {
    p: Params,
    info: Matrix,
    info_inv: Matrix,
    rhs: Vector,
    theta: Vector,
}

impl FisherInformation {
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
}

impl FromParams for FisherInformation {
    fn from_params(v: &serde_json::Value) -> Result<Self, String> {
        let p: Params = serde_json::from_value(v.clone()).map_err(|e| e.to_string())?;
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

impl PluginMeasure for FisherInformation {
    fn evaluate(&self, samples: &[Vector], out: &mut [f64]) {
        for (s, o) in samples.iter().zip(out.iter_mut()) {
            let f = self.features(s[self.p.component.min(s.len() - 1)]);
            *o = (1.0 + f.dot(&(&self.info_inv * &f)) / self.p.noise_variance).ln();
        }
    }
    fn observe(&mut self, z: &Vector, y: &Vector) {
        let f = self.features(z[self.p.component.min(z.len() - 1)]);
        let w = 1.0 / self.p.noise_variance;
        self.info += &f * f.transpose() * w;
        self.rhs += &f * (y[0] * w);
        // Sherman–Morrison keeps I⁻¹ current in O(n²).
        let g = &self.info_inv * &f;
        let denom = 1.0 + w * f.dot(&g);
        self.info_inv -= &g * g.transpose() * (w / denom);
        self.theta = &self.info_inv * &self.rhs;
    }
}

kle3_core::export_plugin!(
    name = "fisher_information",
    plants = [],
    measures = [(
        "fisher_information",
        "harmonics, period, noise_variance, prior, component",
        FisherInformation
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
}
