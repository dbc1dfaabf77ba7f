//! Fixed-step integrators over a [`Plant`]: explicit Euler, semi-implicit Euler, RK4.

use serde::{Deserialize, Serialize};

use crate::linalg::Vector;
use crate::plant::Plant;

/// A fixed-step integration scheme.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// x⁺ = x + dt·f(x, u). First order.
    Euler,
    /// For x = (q, v) (a plant with `Dims::nq`): v⁺ = v + dt·v̇(q, v, u), then
    /// q⁺ = q + dt·q̇(q, v⁺, u). First order, symplectic for separable mechanical systems.
    /// On a plant without `nq` it is explicit Euler.
    SemiImplicitEuler,
    /// Classical 4th-order Runge–Kutta.
    #[default]
    Rk4,
}

/// Scratch vectors for [`Integrator::step`], so a step does not allocate. Size nx.
#[derive(Debug, Clone)]
pub struct IntegratorWorkspace {
    k1: Vector,
    k2: Vector,
    k3: Vector,
    k4: Vector,
    tmp: Vector,
    /// The state between substeps ([`Integrator::step_n`]).
    cur: Vector,
}

impl IntegratorWorkspace {
    /// A workspace for states of length `nx`.
    pub fn new(nx: usize) -> Self {
        Self {
            k1: Vector::zeros(nx),
            k2: Vector::zeros(nx),
            k3: Vector::zeros(nx),
            k4: Vector::zeros(nx),
            tmp: Vector::zeros(nx),
            cur: Vector::zeros(nx),
        }
    }
}

impl Integrator {
    /// Order of accuracy of the global error (1 for the Euler schemes, 4 for RK4).
    pub fn order(self) -> u32 {
        match self {
            Integrator::Euler | Integrator::SemiImplicitEuler => 1,
            Integrator::Rk4 => 4,
        }
    }

    /// `substeps` steps of length dt/substeps under constant `u` (one control period of a stiff
    /// model; [`Plant::substeps`]), writing x(t + dt) into `next` (`next` may not alias `x`).
    /// `substeps` = 1 is [`Self::step`]; 0 is taken as 1. No allocation.
    #[allow(clippy::too_many_arguments)]
    pub fn step_n<P: Plant + ?Sized>(
        self,
        plant: &P,
        x: &Vector,
        u: &Vector,
        dt: f64,
        substeps: usize,
        ws: &mut IntegratorWorkspace,
        next: &mut Vector,
    ) {
        if substeps <= 1 {
            return self.step(plant, x, u, dt, ws, next);
        }
        let h = dt / substeps as f64;
        let mut cur = std::mem::take(&mut ws.cur);
        cur.copy_from(x);
        for _ in 0..substeps {
            self.step(plant, &cur, u, h, ws, next);
            cur.copy_from(next);
        }
        ws.cur = cur;
    }

    /// Advances `x` by `dt` seconds under constant `u`, writing the result into `next`
    /// (`next` may not alias `x`). No allocation.
    pub fn step<P: Plant + ?Sized>(
        self,
        plant: &P,
        x: &Vector,
        u: &Vector,
        dt: f64,
        ws: &mut IntegratorWorkspace,
        next: &mut Vector,
    ) {
        match self {
            Integrator::Euler => {
                plant.dynamics(x, u, &mut ws.k1);
                next.copy_from(x);
                next.axpy(dt, &ws.k1, 1.0);
            }
            Integrator::SemiImplicitEuler => match plant.dims().nq {
                Some(nq) => {
                    plant.dynamics(x, u, &mut ws.k1);
                    // v⁺ = v + dt·v̇ in `tmp` = (q, v⁺)
                    ws.tmp.copy_from(x);
                    for i in nq..x.len() {
                        ws.tmp[i] += dt * ws.k1[i];
                    }
                    plant.dynamics(&ws.tmp, u, &mut ws.k2);
                    next.copy_from(&ws.tmp);
                    for i in 0..nq {
                        next[i] += dt * ws.k2[i];
                    }
                }
                None => Integrator::Euler.step(plant, x, u, dt, ws, next),
            },
            Integrator::Rk4 => {
                plant.dynamics(x, u, &mut ws.k1);
                ws.tmp.copy_from(x);
                ws.tmp.axpy(0.5 * dt, &ws.k1, 1.0);
                plant.dynamics(&ws.tmp, u, &mut ws.k2);
                ws.tmp.copy_from(x);
                ws.tmp.axpy(0.5 * dt, &ws.k2, 1.0);
                plant.dynamics(&ws.tmp, u, &mut ws.k3);
                ws.tmp.copy_from(x);
                ws.tmp.axpy(dt, &ws.k3, 1.0);
                plant.dynamics(&ws.tmp, u, &mut ws.k4);
                next.copy_from(x);
                next.axpy(dt / 6.0, &ws.k1, 1.0);
                next.axpy(dt / 3.0, &ws.k2, 1.0);
                next.axpy(dt / 3.0, &ws.k3, 1.0);
                next.axpy(dt / 6.0, &ws.k4, 1.0);
            }
        }
    }
}
