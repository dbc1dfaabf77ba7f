//! Linear plants: ẋ = Ax + Bu, and the linearisation of any plant about (x₀, u₀).

use crate::linalg::{check_finite, check_shape, check_square, Matrix, MatrixError, Vector};
use crate::plant::{check_len, Bounds, DimensionError, Dims, Plant};

/// Why a linear plant could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinearError {
    /// A, B or a bound has the wrong shape or a non-finite entry.
    #[error(transparent)]
    Matrix(#[from] MatrixError),
    /// x₀, u₀ or the bounds have the wrong length.
    #[error(transparent)]
    Dimension(#[from] DimensionError),
    /// The plant returned a non-finite value at the linearisation point.
    #[error("linearisation at (x0, u0): {what} is not finite")]
    NonFinite { what: String },
}

/// ẋ = A x + B u, with A nx×nx and B nx×nu (unbounded controls unless [`Self::with_bounds`]).
#[derive(Debug, Clone)]
pub struct LinearPlant {
    a: Matrix,
    b: Matrix,
    dims: Dims,
    bounds: Bounds,
}

impl LinearPlant {
    /// A linear plant from A (nx×nx) and B (nx×nu); refuses non-square A, a B with the wrong
    /// number of rows and non-finite entries.
    pub fn new(a: Matrix, b: Matrix) -> Result<Self, LinearError> {
        check_square("A", &a)?;
        check_shape("B", &b, a.nrows(), b.ncols())?;
        check_finite("A", &a)?;
        check_finite("B", &b)?;
        let dims = Dims::new(a.nrows(), b.ncols());
        let bounds = Bounds::unbounded(b.ncols());
        Ok(Self { a, b, dims, bounds })
    }

    /// Replaces the control bounds (length nu).
    pub fn with_bounds(mut self, bounds: Bounds) -> Result<Self, LinearError> {
        if bounds.len() != self.dims.nu {
            return Err(DimensionError {
                what: "control bounds".into(),
                expected: self.dims.nu,
                got: bounds.len(),
            }
            .into());
        }
        self.bounds = bounds;
        Ok(self)
    }

    /// Replaces the state and control names (same dimensions required).
    pub fn with_dims(mut self, dims: Dims) -> Result<Self, LinearError> {
        if dims.nx != self.dims.nx || dims.nu != self.dims.nu {
            return Err(DimensionError {
                what: "dims (nx, nu)".into(),
                expected: self.dims.nx,
                got: dims.nx,
            }
            .into());
        }
        self.dims = dims;
        Ok(self)
    }

    /// A (nx×nx).
    pub fn a(&self) -> &Matrix {
        &self.a
    }

    /// B (nx×nu).
    pub fn b(&self) -> &Matrix {
        &self.b
    }
}

impl Plant for LinearPlant {
    fn dims(&self) -> &Dims {
        &self.dims
    }
    fn control_bounds(&self) -> &Bounds {
        &self.bounds
    }
    fn dynamics(&self, x: &Vector, u: &Vector, xdot: &mut Vector) {
        xdot.gemv(1.0, &self.a, x, 0.0);
        xdot.gemv(1.0, &self.b, u, 1.0);
    }
    fn jacobians(&self, _x: &Vector, _u: &Vector, fx: &mut Matrix, fu: &mut Matrix) {
        fx.copy_from(&self.a);
        fu.copy_from(&self.b);
    }
    fn control_matrix(&self, _x: &Vector, h: &mut Matrix) {
        h.copy_from(&self.b);
    }
    fn has_constant_jacobians(&self) -> bool {
        true
    }
}

/// The first-order Taylor model of a plant about (x₀, u₀):
/// ẋ = f(x₀, u₀) + A (x − x₀) + B (u − u₀), with A = f_x(x₀, u₀), B = f_u(x₀, u₀).
/// Keeps the source plant's names and control bounds.
#[derive(Debug, Clone)]
pub struct Linearized {
    linear: LinearPlant,
    x0: Vector,
    u0: Vector,
    f0: Vector,
    /// The source plant's [`Plant::substeps`]: a stiff model's linearisation is as stiff.
    substeps: usize,
}

impl Linearized {
    /// Linearises `plant` about (x₀, u₀) using the plant's own [`Plant::jacobians`]; it keeps
    /// the plant's [`Plant::substeps`] (its stiffness is the plant's).
    pub fn new<P: Plant + ?Sized>(
        plant: &P,
        x0: &Vector,
        u0: &Vector,
    ) -> Result<Self, LinearError> {
        let d = plant.dims().clone();
        check_len("x0", x0, d.nx)?;
        check_len("u0", u0, d.nu)?;
        let mut a = Matrix::zeros(d.nx, d.nx);
        let mut b = Matrix::zeros(d.nx, d.nu);
        let mut f0 = Vector::zeros(d.nx);
        plant.dynamics(x0, u0, &mut f0);
        plant.jacobians(x0, u0, &mut a, &mut b);
        for (what, ok) in [
            ("f(x0, u0)", f0.iter().all(|v| v.is_finite())),
            ("A = ∂f/∂x", a.iter().all(|v| v.is_finite())),
            ("B = ∂f/∂u", b.iter().all(|v| v.is_finite())),
        ] {
            if !ok {
                return Err(LinearError::NonFinite { what: what.into() });
            }
        }
        let linear = LinearPlant::new(a, b)?
            .with_dims(d)?
            .with_bounds(plant.control_bounds().clone())?;
        Ok(Self {
            linear,
            x0: x0.clone(),
            u0: u0.clone(),
            f0,
            substeps: plant.substeps(),
        })
    }

    /// A = ∂f/∂x at (x₀, u₀).
    pub fn a(&self) -> &Matrix {
        self.linear.a()
    }
    /// B = ∂f/∂u at (x₀, u₀).
    pub fn b(&self) -> &Matrix {
        self.linear.b()
    }
    /// The linearisation point's state x₀.
    pub fn x0(&self) -> &Vector {
        &self.x0
    }
    /// The linearisation point's control u₀.
    pub fn u0(&self) -> &Vector {
        &self.u0
    }
    /// f(x₀, u₀) (zero at an equilibrium).
    pub fn f0(&self) -> &Vector {
        &self.f0
    }
    /// The (A, B) part as a [`LinearPlant`] in deviation coordinates (x − x₀, u − u₀).
    pub fn deviation_plant(&self) -> &LinearPlant {
        &self.linear
    }
}

impl Plant for Linearized {
    fn dims(&self) -> &Dims {
        self.linear.dims()
    }
    fn control_bounds(&self) -> &Bounds {
        self.linear.control_bounds()
    }
    fn dynamics(&self, x: &Vector, u: &Vector, xdot: &mut Vector) {
        // ẋ = f0 + A x − A x0 + B u − B u0, without temporaries.
        xdot.copy_from(&self.f0);
        xdot.gemv(1.0, self.linear.a(), x, 1.0);
        xdot.gemv(-1.0, self.linear.a(), &self.x0, 1.0);
        xdot.gemv(1.0, self.linear.b(), u, 1.0);
        xdot.gemv(-1.0, self.linear.b(), &self.u0, 1.0);
    }
    fn jacobians(&self, x: &Vector, u: &Vector, fx: &mut Matrix, fu: &mut Matrix) {
        self.linear.jacobians(x, u, fx, fu);
    }
    fn control_matrix(&self, x: &Vector, h: &mut Matrix) {
        self.linear.control_matrix(x, h);
    }
    fn has_constant_jacobians(&self) -> bool {
        true
    }
    fn substeps(&self) -> usize {
        self.substeps
    }
}
