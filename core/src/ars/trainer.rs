//! ARS V2-t (Mania, Guy & Recht 2018, Algorithm 2): basic random search over the weights M of
//! u = sat(M (y − ȳ) ⊘ σ_y), with states normalised by their running statistics (V2) and the
//! update from the top b of N directions (-t).

use serde::{Deserialize, Serialize};

use super::normaliser::StateNormaliser;
use crate::cost::TaskCost;
use crate::linalg::Vector;
use crate::plant::Plant;
use crate::splitmix::SplitMix64;

/// ARS hyper-parameters and the rollouts they run. Times in seconds.
#[derive(
    Debug,
    Clone,
    PartialEq,
    Serialize,
    Deserialize,
    documented::DocumentedFields,
    schemars::JsonSchema,
)]
#[serde(deny_unknown_fields, default)]
pub struct ArsSettings {
    /// Iterations (updates of M). Default 30.
    pub iterations: usize,
    /// Directions N: random perturbations δₖ of M per iteration, each rolled out as M ± νδₖ. Default 8.
    pub directions: usize,
    /// Top directions b (≤ N) by max(r₊, r₋) used in the update. Default 4.
    pub top: usize,
    /// Step size α of M += α/(b σ_R) Σ (r₊ − r₋) δₖ. Default 0.02.
    pub step_size: f64,
    /// Exploration noise ν: the scale of the perturbations of M. Default 0.03.
    pub noise: f64,
    /// Control period dt \[s\] (the world is stepped with it). Default 0.01.
    pub dt: f64,
    /// Episode length \[s\]. Default 2.
    pub episode: f64,
    /// Reward per second of an episode that has not terminated (added to −ℓ(x, u)). Default 1.
    pub alive_bonus: f64,
    /// Each rollout starts at x₀ plus uniform noise U[−a, a] on every state \[state units\]. Default 0.01.
    pub initial_noise: f64,
    /// Smallest standard deviation the normaliser divides by \[state units\]. Default 0.01.
    pub std_floor: f64,
    /// Keep every k-th step of every rollout in the data set (1 = all). Default 5.
    pub record_every: usize,
    /// Seed of the directions and initial states (SplitMix64: the same on every machine). Default 0.
    pub seed: u64,
    /// Threads for the rollouts (0 = all cores). The result does not depend on it. Default 0.
    pub threads: usize,
}

impl Default for ArsSettings {
    fn default() -> Self {
        Self {
            iterations: 30,
            directions: 8,
            top: 4,
            step_size: 0.02,
            noise: 0.03,
            dt: 0.01,
            episode: 2.0,
            alive_bonus: 1.0,
            initial_noise: 0.01,
            std_floor: 0.01,
            record_every: 5,
            seed: 0,
            threads: 0,
        }
    }
}

/// A setting out of range: the field, its value and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("setting `{field}` = {value}: expected {expected}")]
pub struct ArsSettingsError {
    /// The field.
    pub field: &'static str,
    /// Its value.
    pub value: String,
    /// What is accepted.
    pub expected: &'static str,
}

/// Most steps of one episode (bounds the memory of a rollout).
const MAX_EPISODE_STEPS: usize = 10_000_000;

impl ArsSettings {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), ArsSettingsError> {
        let e = |field, value: String, expected| {
            Err(ArsSettingsError {
                field,
                value,
                expected,
            })
        };
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if self.iterations == 0 {
            return e("iterations", "0".into(), "at least 1");
        }
        if self.directions == 0 {
            return e("directions", "0".into(), "at least 1");
        }
        if self.top == 0 || self.top > self.directions {
            return e("top", self.top.to_string(), "1 ≤ top ≤ directions");
        }
        for (f, v) in [
            ("step_size", self.step_size),
            ("noise", self.noise),
            ("dt", self.dt),
            ("episode", self.episode),
            ("std_floor", self.std_floor),
        ] {
            if !pos(v) {
                return e(f, v.to_string(), "a finite value > 0");
            }
        }
        if self.episode / self.dt > MAX_EPISODE_STEPS as f64 {
            return e(
                "episode",
                self.episode.to_string(),
                "at most 10⁷ steps of dt",
            );
        }
        for (f, v) in [
            ("alive_bonus", self.alive_bonus),
            ("initial_noise", self.initial_noise),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return e(f, v.to_string(), "a finite value ≥ 0");
            }
        }
        if self.record_every == 0 {
            return e("record_every", "0".into(), "at least 1");
        }
        Ok(())
    }
    fn steps(&self) -> usize {
        (self.episode / self.dt).round().max(1.0) as usize
    }
}

/// What to train on.
pub struct TrainProblem<'a> {
    /// Makes a world (one per thread: a plant may keep a workspace behind a lock).
    pub make_plant: &'a (dyn Fn() -> Box<dyn Plant> + Sync),
    /// The running cost ℓ(x, u): the reward per second is alive_bonus − ℓ.
    pub cost: &'a dyn TaskCost,
    /// The initial state x₀ (length nx).
    pub x0: Vector,
    /// The observed states (indices into x): the policy's inputs y.
    pub observed: Vec<usize>,
    /// (state index, lower, upper): the episode ends when a state leaves its range.
    pub terminate: Vec<(usize, f64, f64)>,
}

/// Why training stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrainError {
    /// A setting is out of range.
    #[error(transparent)]
    Settings(#[from] ArsSettingsError),
    /// The world returned a non-finite state.
    #[error("iteration {iteration}: the world's state became non-finite (`{state}` = {value}) at t = {t:.3} s of a rollout")]
    NonFinite {
        /// The iteration.
        iteration: usize,
        /// The state's name.
        state: String,
        /// Its value.
        value: f64,
        /// Time in the rollout \[s\].
        t: f64,
    },
    /// Interrupted by the caller.
    #[error("interrupted after {0} iterations")]
    Interrupted(usize),
}

/// One rollout's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct Rollout {
    /// Σ (alive_bonus − ℓ(x, u))·dt over the steps taken.
    pub reward: f64,
    /// Steps before the end or a termination.
    pub steps: usize,
    /// Whether a state left its range.
    pub terminated: bool,
}

/// One iteration's numbers.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Iteration {
    /// Iteration index (0-based).
    pub iteration: usize,
    /// Mean reward of the 2N perturbed rollouts.
    pub mean_reward: f64,
    /// Reward of the policy after the update (one rollout from x₀ without perturbation).
    pub eval_reward: f64,
    /// Steps survived by that rollout.
    pub eval_steps: usize,
    /// σ_R: the standard deviation of the 2b rewards used in the update.
    pub reward_std: f64,
}

/// A training's result.
#[derive(Debug, Clone)]
pub struct Trained {
    /// M, nu rows of ny weights.
    pub weights: Vec<Vec<f64>>,
    /// The normaliser after the last iteration.
    pub normaliser: StateNormaliser,
    /// Every iteration.
    pub history: Vec<Iteration>,
    /// Recorded steps of every rollout: (x, u, (x⁺ − x)/dt).
    pub dataset: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)>,
    /// The final evaluation rollout's states, every step (from x₀, no perturbation).
    pub evaluation: Vec<Vec<f64>>,
}

/// Standard normal numbers by Box–Muller from SplitMix64 (a stream per seed).
fn normals(seed: u64, n: usize) -> Vec<f64> {
    let mut g = SplitMix64::new(seed);
    let mut u = vec![0.0; 2 * n.div_ceil(2)];
    g.fill_unit(&mut u);
    let mut out = Vec::with_capacity(u.len());
    for p in u.chunks_exact(2) {
        let r = (-2.0 * (1.0 - p[0]).ln()).sqrt();
        let a = std::f64::consts::TAU * p[1];
        out.push(r * a.cos());
        out.push(r * a.sin());
    }
    out.truncate(n);
    out
}

fn stream(seed: u64, iteration: usize, k: usize, what: u64) -> u64 {
    seed ^ (iteration as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
        ^ (k as u64).wrapping_mul(0xbf58_476d_1ce4_e5b9)
        ^ what.wrapping_mul(0x94d0_49bb_1331_11eb)
}

/// A rollout's policy: M (nu × ny, row-major), the normaliser's mean and std.
struct Linear<'a> {
    m: &'a [f64],
    mean: &'a [f64],
    std: &'a [f64],
}

struct RolloutOut {
    r: Rollout,
    norm: StateNormaliser,
    rows: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)>,
    states: Vec<Vec<f64>>,
    non_finite: Option<(usize, f64, f64)>,
}

fn rollout(
    plant: &dyn Plant,
    p: &TrainProblem<'_>,
    s: &ArsSettings,
    pol: &Linear<'_>,
    start_seed: u64,
    keep_states: bool,
) -> RolloutOut {
    let (nx, nu, ny) = (p.x0.len(), plant.dims().nu, p.observed.len());
    let mut x = p.x0.clone();
    if s.initial_noise > 0.0 {
        let mut g = SplitMix64::new(start_seed);
        let mut r = vec![0.0; nx];
        g.fill_unit(&mut r);
        for i in 0..nx {
            x[i] += s.initial_noise * (2.0 * r[i] - 1.0);
        }
    }
    let bounds = plant.control_bounds();
    let (mut u, mut next) = (Vector::zeros(nu), Vector::zeros(nx));
    let mut out = RolloutOut {
        r: Rollout {
            reward: 0.0,
            steps: 0,
            terminated: false,
        },
        norm: StateNormaliser::new(ny),
        rows: Vec::new(),
        states: Vec::new(),
        non_finite: None,
    };
    let mut y = vec![0.0; ny];
    for k in 0..s.steps() {
        for (j, &i) in p.observed.iter().enumerate() {
            y[j] = x[i];
        }
        out.norm.push(&y);
        for i in 0..nu {
            let mut ui = 0.0;
            for j in 0..ny {
                ui += pol.m[i * ny + j] * (y[j] - pol.mean[j]) / pol.std[j];
            }
            u[i] = ui;
        }
        bounds.clamp(&mut u);
        plant.step(&x, &u, s.dt, &mut next);
        if let Some(i) = (0..nx).find(|&i| !next[i].is_finite()) {
            out.non_finite = Some((i, next[i], k as f64 * s.dt));
            return out;
        }
        out.r.reward += (s.alive_bonus - p.cost.running(&x, &u)) * s.dt;
        out.r.steps += 1;
        if k % s.record_every == 0 {
            let rate: Vec<f64> = (0..nx).map(|i| (next[i] - x[i]) / s.dt).collect();
            out.rows
                .push((x.as_slice().to_vec(), u.as_slice().to_vec(), rate));
        }
        if keep_states {
            out.states.push(x.as_slice().to_vec());
        }
        x.copy_from(&next);
        if p.terminate
            .iter()
            .any(|&(i, lo, hi)| !(lo..=hi).contains(&x[i]))
        {
            out.r.terminated = true;
            break;
        }
    }
    if keep_states {
        out.states.push(x.as_slice().to_vec());
    }
    out
}

/// Runs ARS: `progress` sees every iteration and returns false to stop (an interrupt).
pub fn train(
    p: &TrainProblem<'_>,
    s: &ArsSettings,
    progress: &mut dyn FnMut(&Iteration) -> bool,
) -> Result<Trained, TrainError> {
    s.validate()?;
    let probe = (p.make_plant)();
    let (nu, ny) = (probe.dims().nu, p.observed.len());
    let names = probe.dims().state_names.clone();
    let mut m = vec![0.0; nu * ny];
    let mut norm = StateNormaliser::new(ny);
    let threads = if s.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        s.threads
    };
    let mut plants: Vec<Box<dyn Plant>> = vec![probe];
    while plants.len() < threads {
        plants.push((p.make_plant)());
    }
    let mut history = Vec::with_capacity(s.iterations);
    let mut dataset = Vec::new();
    let non_finite = |iteration: usize, (i, value, t): (usize, f64, f64)| TrainError::NonFinite {
        iteration,
        state: names[i].clone(),
        value,
        t,
    };
    for it in 0..s.iterations {
        let mean = norm.mean().to_vec();
        let std = norm.std(s.std_floor);
        let deltas: Vec<Vec<f64>> = (0..s.directions)
            .map(|k| normals(stream(s.seed, it, k, 1), nu * ny))
            .collect();
        // Rollout j: direction j / 2, sign + for even j; both signs share an initial state.
        let jobs = 2 * s.directions;
        let results: Vec<RolloutOut> = std::thread::scope(|scope| {
            let handles: Vec<_> = plants
                .iter()
                .enumerate()
                .map(|(t, plant)| {
                    let (m, mean, std, deltas) = (&m, &mean, &std, &deltas);
                    scope.spawn(move || {
                        (t..jobs)
                            .step_by(threads)
                            .map(|j| {
                                let (k, sign) = (j / 2, if j % 2 == 0 { 1.0 } else { -1.0 });
                                let mk: Vec<f64> = m
                                    .iter()
                                    .zip(&deltas[k])
                                    .map(|(a, d)| a + sign * s.noise * d)
                                    .collect();
                                let pol = Linear { m: &mk, mean, std };
                                (
                                    j,
                                    rollout(&**plant, p, s, &pol, stream(s.seed, it, k, 2), false),
                                )
                            })
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            let mut all: Vec<(usize, RolloutOut)> = handles
                .into_iter()
                .flat_map(|h| h.join().expect("a rollout thread panicked"))
                .collect();
            all.sort_by_key(|(j, _)| *j);
            all.into_iter().map(|(_, r)| r).collect()
        });
        if let Some(nf) = results.iter().find_map(|r| r.non_finite) {
            return Err(non_finite(it, nf));
        }
        let r_plus: Vec<f64> = results.iter().step_by(2).map(|r| r.r.reward).collect();
        let r_minus: Vec<f64> = results
            .iter()
            .skip(1)
            .step_by(2)
            .map(|r| r.r.reward)
            .collect();
        let mut order: Vec<usize> = (0..s.directions).collect();
        order.sort_by(|&a, &b| {
            let (ma, mb) = (r_plus[a].max(r_minus[a]), r_plus[b].max(r_minus[b]));
            mb.total_cmp(&ma)
        });
        let top = &order[..s.top];
        let used: Vec<f64> = top.iter().flat_map(|&k| [r_plus[k], r_minus[k]]).collect();
        let mu = used.iter().sum::<f64>() / used.len() as f64;
        let sigma_r =
            (used.iter().map(|r| (r - mu).powi(2)).sum::<f64>() / used.len() as f64).sqrt();
        if sigma_r > 0.0 {
            let scale = s.step_size / (s.top as f64 * sigma_r);
            for &k in top {
                let diff = r_plus[k] - r_minus[k];
                for (mi, d) in m.iter_mut().zip(&deltas[k]) {
                    *mi += scale * diff * d;
                }
            }
        }
        // V2: the states of this iteration's rollouts join the normaliser.
        for r in &results {
            norm.merge(&r.norm);
        }
        for r in results {
            dataset.extend(r.rows);
        }
        let mean_reward = (r_plus.iter().sum::<f64>() + r_minus.iter().sum::<f64>()) / jobs as f64;
        let (mean, std) = (norm.mean().to_vec(), norm.std(s.std_floor));
        let eval = rollout(
            &*plants[0],
            p,
            &ArsSettings {
                initial_noise: 0.0,
                ..s.clone()
            },
            &Linear {
                m: &m,
                mean: &mean,
                std: &std,
            },
            0,
            false,
        );
        if let Some(nf) = eval.non_finite {
            return Err(non_finite(it, nf));
        }
        let rec = Iteration {
            iteration: it,
            mean_reward,
            eval_reward: eval.r.reward,
            eval_steps: eval.r.steps,
            reward_std: sigma_r,
        };
        let go_on = progress(&rec);
        history.push(rec);
        if !go_on {
            return Err(TrainError::Interrupted(it + 1));
        }
    }
    let (mean, std) = (norm.mean().to_vec(), norm.std(s.std_floor));
    let eval = rollout(
        &*plants[0],
        p,
        &ArsSettings {
            initial_noise: 0.0,
            ..s.clone()
        },
        &Linear {
            m: &m,
            mean: &mean,
            std: &std,
        },
        0,
        true,
    );
    Ok(Trained {
        weights: m.chunks(ny.max(1)).map(|r| r.to_vec()).collect(),
        normaliser: norm,
        history,
        dataset,
        evaluation: eval.states,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::{diag, Matrix};
    use crate::linear::LinearPlant;
    use crate::QuadraticCost;

    /// ẋ = u on one state, ℓ = x² + u² (Q = R = 2 in ½-form): the optimal feedback is u = −x
    /// (LQR: P = 1, K = 1). A gain k costs J(k) = x₀² (1 + k²)/(2k) (1 − e^{−2kT}) from x₀,
    /// minimal (≈ x₀²) at k = 1; M = 0 costs x₀² T.
    #[test]
    fn ars_approaches_the_lqr_optimum_of_a_scalar_integrator() {
        let make = || {
            Box::new(
                LinearPlant::new(
                    Matrix::from_element(1, 1, 0.0),
                    Matrix::from_element(1, 1, 1.0),
                )
                .unwrap(),
            ) as Box<dyn Plant>
        };
        let cost = QuadraticCost::new(
            diag(&[2.0]),
            diag(&[2.0]),
            diag(&[0.0]),
            Vector::zeros(1),
            Vector::zeros(1),
        )
        .unwrap();
        // Starts in U[−1, 1] about 0: the normaliser's mean stays near the equilibrium.
        let p = TrainProblem {
            make_plant: &make,
            cost: &cost,
            x0: Vector::zeros(1),
            observed: vec![0],
            terminate: vec![],
        };
        let s = ArsSettings {
            iterations: 60,
            directions: 4,
            top: 2,
            step_size: 0.05,
            noise: 0.05,
            episode: 3.0,
            alive_bonus: 0.0,
            initial_noise: 1.0,
            std_floor: 1e-3,
            threads: 2,
            ..ArsSettings::default()
        };
        let j = |k: f64| (1.0 + k * k) / (2.0 * k) * (1.0 - (-2.0 * k * 3.0).exp());
        let opt = j(1.0);
        // Over seeds 0–19 (measured): 19 of 20 gains within 5 % of the optimal cost (k in
        // 0.76–1.22), seed 4 at k = 0.22 (J = 1.73 opt, still better than M = 0's 3 opt).
        // Asserted: at least 16 of 20 within 5 %, every one better than M = 0.
        let mut near = 0;
        for seed in 0..20 {
            let t = train(&p, &ArsSettings { seed, ..s.clone() }, &mut |_| true).unwrap();
            let k = -t.weights[0][0] / t.normaliser.std(s.std_floor)[0];
            assert!(
                k > 0.0 && j(k) < 2.5 * opt,
                "seed {seed}: gain {k}, J = {}",
                j(k)
            );
            near += usize::from(j(k) < 1.05 * opt);
        }
        assert!(near >= 16, "{near} of 20 seeds within 5 % of the optimum");
        let t = train(&p, &s, &mut |_| true).unwrap();
        let t1 = train(&p, &ArsSettings { threads: 1, ..s }, &mut |_| true).unwrap();
        assert_eq!(t1.weights, t.weights);
    }
}
