// Shared by the control-cycle bench and `examples/cycle_stats.rs`.
use kle3_core::explore::{Kle3Controller, Kle3Settings, SearchDomain};
use kle3_core::{Bounds, Dims, LinearPlant, LqrPolicy, Matrix, QuadraticCost, Vector};

fn controller(
    n: usize,
    m: usize,
    dt: f64,
    horizon: f64,
    samples: usize,
    memory_pts: usize,
    domain_dims: usize,
) -> Kle3Controller {
    // A chain of double integrators (cart-like): x = (q, v), q̈ = B u mixing.
    let half = n / 2;
    let mut a = Matrix::zeros(n, n);
    for i in 0..half {
        a[(i, half + i)] = 1.0;
        a[(half + i, (i + 1) % half)] = 0.5; // weak coupling makes it nontrivial
    }
    let b = Matrix::from_fn(n, m, |i, j| {
        if i >= half {
            (1.0 + (i * 7 + j * 3) as f64).sin()
        } else {
            0.0
        }
    });
    let names: Vec<String> = (0..n).map(|i| format!("x{i}")).collect();
    let controls: Vec<String> = (0..m).map(|i| format!("u{i}")).collect();
    let plant = LinearPlant::new(a.clone(), b.clone())
        .unwrap()
        .with_dims(Dims::named(names.clone(), controls))
        .unwrap()
        .with_bounds(Bounds::symmetric(m, 10.0).unwrap())
        .unwrap();
    let policy = LqrPolicy::continuous(
        &a,
        &b,
        &Matrix::identity(n, n),
        &Matrix::identity(m, m),
        &Vector::zeros(n),
        &Vector::zeros(m),
        Bounds::symmetric(m, 10.0).unwrap(),
    )
    .unwrap();
    let cost = QuadraticCost::new(
        Matrix::identity(n, n) * 0.01,
        Matrix::zeros(m, m),
        Matrix::zeros(n, n),
        Vector::zeros(n),
        Vector::zeros(m),
    )
    .unwrap();
    let spec: Vec<(&str, f64, f64)> = names[..domain_dims]
        .iter()
        .map(|s| (s.as_str(), -1.0, 1.0))
        .collect();
    let domain = SearchDomain::new(&plant.dims().clone(), &spec).unwrap();
    let settings = Kle3Settings {
        dt,
        horizon,
        memory: memory_pts as f64 * dt,
        samples,
        kl_weight: 10.0,
        ..Default::default()
    };
    use kle3_core::Plant;
    Kle3Controller::new(
        Box::new(plant),
        Box::new(policy),
        Box::new(cost),
        domain,
        &(Matrix::identity(domain_dims, domain_dims) * 0.1),
        &(Matrix::identity(m, m) * 0.1),
        settings,
    )
    .unwrap()
}

/// One benchmark size: n, m, dt \[s\], horizon \[s\], samples N, remembered points, domain dims.
pub struct Size {
    pub name: &'static str,
    pub n: usize,
    pub m: usize,
    pub dt: f64,
    pub horizon: f64,
    pub samples: usize,
    pub memory: usize,
    pub domain: usize,
}

/// The two sizes: the cart double pendulum's and the quadrotor's.
pub const SIZES: [Size; 2] = [
    Size {
        name: "cycle cart-double-pendulum size (n=6 m=1 H=100 N=20)",
        n: 6,
        m: 1,
        dt: 0.002,
        horizon: 0.2,
        samples: 20,
        memory: 100,
        domain: 1,
    },
    Size {
        name: "cycle quadrotor size (n=22 m=4 H=20 N=100)",
        n: 22,
        m: 4,
        dt: 0.005,
        horizon: 0.1,
        samples: 100,
        memory: 20,
        domain: 22,
    },
];

/// The controller of a size with its memory full of visited points, and the state it plans
/// from.
pub fn ready(s: &Size) -> (Kle3Controller, Vector) {
    let mut ctl = controller(s.n, s.m, s.dt, s.horizon, s.samples, s.memory, s.domain);
    let x = Vector::from_fn(s.n, |i, _| 0.1 * ((i as f64) * 0.7).sin());
    let u = Vector::zeros(s.m);
    for i in 0..s.memory {
        ctl.remember(&(&x * (1.0 - i as f64 / s.memory as f64)), &u);
    }
    (ctl, x)
}

/// The bench's importance: a bump at 0.5 in the first domain coordinate.
pub fn imp(s: &[Vector], out: &mut [f64]) {
    for (o, si) in out.iter_mut().zip(s) {
        *o = (-(si[0] - 0.5).powi(2) * 4.0).exp();
    }
}
