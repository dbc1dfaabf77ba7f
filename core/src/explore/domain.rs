//! The search domain 𝒳ᵛ: a box over named components of the state x and the control u, and the
//! projection x_v = Π [x; u].

use crate::linalg::Vector;
use crate::plant::Dims;

/// One coordinate of the search space: a component of x or of u.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Component {
    /// State component index (0 ≤ i < nx).
    State(usize),
    /// Control component index (0 ≤ i < nu).
    Control(usize),
}

/// Why a search domain was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DomainError {
    /// No components given.
    #[error("search domain: no components given (expected at least one state or control name)")]
    Empty,
    /// A name is neither a state nor a control of the plant.
    #[error("search domain: `{name}` is not a state or control of the plant{hint}; expected one of: {available}")]
    UnknownComponent {
        name: String,
        hint: String,
        available: String,
    },
    /// A component appears twice.
    #[error("search domain: `{name}` appears twice")]
    Duplicate { name: String },
    /// lower ≥ upper, or a bound is not finite.
    #[error(
        "search domain: bounds of `{name}` are [{lower}, {upper}]; expected finite lower < upper"
    )]
    Bounds {
        name: String,
        lower: f64,
        upper: f64,
    },
}

/// A box lower ≤ x_v ≤ upper over chosen components of (x, u) (d = number of components; units
/// of those components).
#[derive(Debug, Clone)]
pub struct SearchDomain {
    components: Vec<Component>,
    names: Vec<String>,
    lower: Vector,
    upper: Vector,
}

/// The closest name among `candidates` to `name` by edit distance, if it is close enough to be a
/// plausible typo.
pub fn closest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    // Optimal string alignment distance: insertions, deletions, substitutions and adjacent
    // transpositions ("amr" → "arm") each cost 1.
    fn lev(a: &str, b: &str) -> usize {
        let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
        let mut d = vec![vec![0usize; b.len() + 1]; a.len() + 1];
        for (i, row) in d.iter_mut().enumerate() {
            row[0] = i;
        }
        for j in 0..=b.len() {
            d[0][j] = j;
        }
        for i in 1..=a.len() {
            for j in 1..=b.len() {
                let cost = usize::from(a[i - 1] != b[j - 1]);
                d[i][j] = (d[i - 1][j] + 1)
                    .min(d[i][j - 1] + 1)
                    .min(d[i - 1][j - 1] + cost);
                if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                    d[i][j] = d[i][j].min(d[i - 2][j - 2] + 1);
                }
            }
        }
        d[a.len()][b.len()]
    }
    candidates
        .into_iter()
        .map(|c| (lev(name, c), c))
        .filter(|(d, c)| *d <= (c.len().max(name.len()) / 3).max(1))
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

impl SearchDomain {
    /// A domain from `(name, lower, upper)` triples, names looked up among the plant's state
    /// names first, then its control names.
    pub fn new(dims: &Dims, spec: &[(&str, f64, f64)]) -> Result<Self, DomainError> {
        if spec.is_empty() {
            return Err(DomainError::Empty);
        }
        let mut components = Vec::with_capacity(spec.len());
        let mut names = Vec::with_capacity(spec.len());
        for &(name, lo, hi) in spec {
            let c = if let Some(i) = dims.state_names.iter().position(|n| n == name) {
                Component::State(i)
            } else if let Some(i) = dims.control_names.iter().position(|n| n == name) {
                Component::Control(i)
            } else {
                let all = dims.state_names.iter().chain(dims.control_names.iter());
                let hint = closest(name, all.clone().map(String::as_str))
                    .map(|c| format!(" (did you mean `{c}`?)"))
                    .unwrap_or_default();
                return Err(DomainError::UnknownComponent {
                    name: name.into(),
                    hint,
                    available: all.cloned().collect::<Vec<_>>().join(", "),
                });
            };
            if components.contains(&c) {
                return Err(DomainError::Duplicate { name: name.into() });
            }
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(DomainError::Bounds {
                    name: name.into(),
                    lower: lo,
                    upper: hi,
                });
            }
            components.push(c);
            names.push(name.to_string());
        }
        Ok(Self {
            lower: Vector::from_iterator(spec.len(), spec.iter().map(|s| s.1)),
            upper: Vector::from_iterator(spec.len(), spec.iter().map(|s| s.2)),
            components,
            names,
        })
    }

    /// Dimension d of the search space.
    pub fn dim(&self) -> usize {
        self.components.len()
    }
    /// The components, in order.
    pub fn components(&self) -> &[Component] {
        &self.components
    }
    /// Their names.
    pub fn names(&self) -> &[String] {
        &self.names
    }
    /// Lower corner (length d).
    pub fn lower(&self) -> &Vector {
        &self.lower
    }
    /// Upper corner (length d).
    pub fn upper(&self) -> &Vector {
        &self.upper
    }
    /// True when some component is a control (then x_v depends on u = μ(x) in the planner).
    pub fn has_controls(&self) -> bool {
        self.components
            .iter()
            .any(|c| matches!(c, Component::Control(_)))
    }

    /// x_v = Π [x; u] (length d) into `out`.
    pub fn project(&self, x: &Vector, u: &Vector, out: &mut Vector) {
        self.project_slices(x.as_slice(), u.as_slice(), out.as_mut_slice());
    }

    /// [`Self::project`] on slices (x length nx, u length nu, out length d).
    #[inline]
    pub fn project_slices(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        for (o, c) in out.iter_mut().zip(&self.components) {
            *o = match *c {
                Component::State(j) => x[j],
                Component::Control(j) => u[j],
            };
        }
    }

    /// Adds Π_xᵀ g to `gx` (length nx) and Π_uᵀ g to `gu` (length nu), for g of length d.
    pub fn add_project_transpose(&self, g: &[f64], gx: &mut [f64], gu: &mut [f64]) {
        for (i, c) in self.components.iter().enumerate() {
            match *c {
                Component::State(j) => gx[j] += g[i],
                Component::Control(j) => gu[j] += g[i],
            }
        }
    }

    /// The Jacobians Π_x = ∂x_v/∂x (d×nx) and Π_u = ∂x_v/∂u (d×nu).
    pub fn jacobians(&self, nx: usize, nu: usize) -> (crate::Matrix, crate::Matrix) {
        let mut px = crate::Matrix::zeros(self.dim(), nx);
        let mut pu = crate::Matrix::zeros(self.dim(), nu);
        for (i, c) in self.components.iter().enumerate() {
            match *c {
                Component::State(j) => px[(i, j)] = 1.0,
                Component::Control(j) => pu[(i, j)] = 1.0,
            }
        }
        (px, pu)
    }

    /// Quadratic penalty for leaving the box, b(v) = Σᵢ max(0, vᵢ − hiᵢ)² + max(0, loᵢ − vᵢ)²,
    /// and its gradient added (times `scale`) to `grad`. Returns b(v).
    pub fn barrier(&self, v: &Vector, scale: f64, grad: Option<&mut Vector>) -> f64 {
        let mut b = 0.0;
        let mut g = grad;
        for i in 0..v.len() {
            let over = (v[i] - self.upper[i]).max(0.0);
            let under = (self.lower[i] - v[i]).max(0.0);
            b += over * over + under * under;
            if let Some(g) = g.as_deref_mut() {
                g[i] += scale * 2.0 * (over - under);
            }
        }
        b
    }
}
