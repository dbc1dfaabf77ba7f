//! One planning cycle of [`Kle3Controller`] as the named steps of the paper's Algorithm 1:
//! the rollout under μ, the adjoint, μ⋆ and τ, the λ line search, the commit.

use super::*;

/// While the nominal rollout runs, a worker takes up to this many chunk lengths of the adjoint's
/// Jacobians at once ([`crate::explore::adjoint::JacobianFeed::offer`]).
const ROLLOUT_CHUNKS: usize = 4;

impl Kle3Controller {
    /// One planning cycle: Algorithm 1, lines 3–6 of the paper (steps 1–9 of `docs/design.md`).
    /// The line-search workers spin for its length (woken first, so that they are running by
    /// the time the line search posts trials).
    pub(super) fn plan_now(
        &mut self,
        t: f64,
        x: &Vector,
        importance: &mut dyn FnMut(&[Vector], &mut [f64]),
    ) {
        for w in &self.workers {
            w.wake();
        }
        self.plan_cycle(t, x, importance);
        for w in &self.workers {
            w.rest();
        }
    }

    fn plan_cycle(
        &mut self,
        t: f64,
        x: &Vector,
        importance: &mut dyn FnMut(&[Vector], &mut [f64]),
    ) {
        let w_kl = self.kl_weight();
        self.reset_diag(w_kl);
        self.stage_times = StageTimes::default();
        let mut clock = std::time::Instant::now();
        // The time since the last lap \[ns\], and a new lap.
        let mut lap = move || {
            let now = std::time::Instant::now();
            let ns = (now - clock).as_nanos() as u64;
            clock = now;
            ns
        };
        let begun = self.begin_cycle(importance);
        self.stage_times.importance_ns = lap();
        if let Err(ImportanceError::Invalid { index, value }) = begun {
            self.diag.fallback = Some(Fallback::InvalidImportance { index, value });
            return;
        }
        if let Some(threshold) = self.settings.stop_importance {
            if self.p_tilde.iter().all(|p| *p < threshold) {
                self.stopped_at = Some(t);
                self.diag.fallback = Some(Fallback::Stopped);
                return;
            }
        }
        // Line 3: simulate x(t) under μ on the model, and the objective J (eq. 5).
        let j0 = self.rollout_under_mu(x, w_kl);
        let st = &mut self.stage_times;
        st.rollout_kl_ns = self.nom.kl_ns;
        st.rollout_ns = lap().saturating_sub(self.nom.kl_ns);
        let Some(j0) = j0 else {
            return;
        };
        // Line 4: the adjoint ρ(t) (eq. 7) and with it ∂J/∂λ.
        // With workers, they compute the Jacobians of the earlier steps meanwhile.
        let adjoint_ok = self.adj.run(
            &self.p,
            &mut self.coverage,
            w_kl,
            &self.nom,
            &self.workers,
            self.patient_workers,
        );
        self.stage_times.worker_jacobian_steps = self.adj.worker_steps;
        let st = &mut self.stage_times;
        st.adjoint_kl_ns = self.adj.kl_ns;
        st.adjoint_ns = lap().saturating_sub(self.adj.kl_ns);
        if !adjoint_ok {
            self.diag.fallback = Some(Fallback::NonFiniteAdjoint);
            return;
        }
        // Lines 5–6: μ⋆(t) over the horizon (eq. 13, saturated), the mode insertion gradient
        // (eq. 6) and τ = argmin MIG.
        let use_clamp = self.settings.qp == QpMethod::Auto
            && self.r_diag.is_some()
            && self.settings.beta_max.is_none();
        let k_tau = self.mu_star_and_tau(use_clamp);
        if !use_clamp {
            self.mu_star_qp_at(k_tau);
        }
        let mig_tau = self.mig[k_tau];
        self.stage_times.mu_star_ns = lap();
        self.diag.mig_tau = mig_tau;
        self.diag.delta_norm = self.delta.norm();
        if !mig_tau.is_finite() || mig_tau >= -self.settings.mig_threshold {
            return;
        }
        // Line 6: λ by backtracking with re-simulation; then the window is committed.
        // A window may not start at or after a stop time.
        let tau = t + k_tau as f64 * self.p.dt;
        if self
            .settings
            .stop_after
            .is_some_and(|s| tau >= s - 0.5 * self.p.dt)
        {
            return;
        }
        let accepted = self.line_search_lambda(x, w_kl, j0, k_tau, mig_tau);
        let st = &mut self.stage_times;
        st.line_search_ns = lap().saturating_sub(st.line_search_kl_ns);
        if let Some((j, lambda, beta)) = accepted {
            self.commit_window(t, k_tau, j, lambda, beta);
        }
    }

    /// The nominal rollout under μ from `x` and its objective J(0); `None` (with the fallback
    /// recorded) when J is not finite.
    fn rollout_under_mu(&mut self, x: &Vector, w_kl: f64) -> Option<f64> {
        // The workers take the Jacobians of the simulated steps meanwhile (a model whose
        // Jacobians vary; see `JacobianFeed`).
        // Otherwise (constant Jacobians) the first worker forms half of the D_KL's kernel
        // columns.
        let (feed, p, workers) = (&mut self.adj.feed, &self.p, &self.workers);
        feed.begin(p, workers.len(), self.patient_workers);
        let helper = workers
            .first()
            .filter(|_| !feed.is_on())
            .map(|worker| ColumnWorker {
                worker,
                patient: self.patient_workers,
            });
        let j0 = self.nom.simulate_observed(
            p,
            &mut self.coverage,
            w_kl,
            x,
            None,
            None,
            &mut |t, done| feed.offer(p, t, done, ROLLOUT_CHUNKS, workers),
            helper.as_ref().map(|h| h as &dyn ColumnHelper),
        );
        self.diag.j0 = j0;
        self.diag.j_lambda = j0;
        self.diag.kl = self.nom.kl;
        if !j0.is_finite() {
            self.diag.fallback = Some(Fallback::NonFiniteObjective);
            return None;
        }
        Some(j0)
    }

    /// δμ⋆ = μ⋆ − μ at every step (exact clamp, or the saturated unconstrained proxy for the QP
    /// path), MIG(t) = ρᵀh δμ⋆ (eq. 6 for a control-affine model), and the step of τ: the argmin
    /// of MIG (with SAC's optional (t − tᵢ)^β penalty) or now. Leaves δμ⋆(τ) in `self.delta`.
    fn mu_star_and_tau(&mut self, use_clamp: bool) -> usize {
        let (dt, h) = (self.p.dt, self.p.h);
        let mut best = (f64::INFINITY, 0usize);
        let k_range = match self.settings.tau_rule {
            TauRule::Argmin => h,
            TauRule::Now => 1,
        };
        let (lower, upper) = (
            self.p.bounds.lower.as_slice(),
            self.p.bounds.upper.as_slice(),
        );
        let r_inv = self.r_inv.as_slice();
        // The choices made once, not per step.
        let r_diag = self
            .r_diag
            .as_ref()
            .filter(|_| use_clamp)
            .map(|r| r.as_slice());
        let (penalty, power) = (self.settings.tau_penalty, self.settings.tau_penalty_power);
        for k in 0..h {
            let (mu, g) = (self.nom.mus[k].as_slice(), self.adj.g[k].as_slice());
            let delta = self.delta_k[k].as_mut_slice();
            match r_diag {
                Some(rd) => clamp_solution_slices(rd, g, lower, upper, mu, delta),
                None => unconstrained_clamped_slices(r_inv, g, lower, upper, mu, delta),
            }
            // MIG = ρᵀ(f(x, μ⋆) − f(x, μ)) = ρᵀ h δ for a control-affine model.
            let mig = dot_as_nalgebra(&self.adj.g[k], &self.delta_k[k]);
            self.mig[k] = mig;
            if k < k_range {
                let score = if penalty == 0.0 {
                    mig
                } else {
                    mig + penalty * (k as f64 * dt).powf(power)
                };
                if score < best.0 {
                    best = (score, k);
                }
            }
        }
        let k_tau = best.1;
        self.delta.copy_from(&self.delta_k[k_tau]);
        self.diag.qp_status = QpStatus::Clamp;
        k_tau
    }

    /// μ⋆(τ) as the QP of step 6 (box bounds and, if set, the Lyapunov-rate cap
    /// V_x h (u − μ) ≤ β_max); updates δμ⋆(τ) and MIG(τ).
    fn mu_star_qp_at(&mut self, k_tau: usize) {
        let xk = &self.nom.xs[k_tau];
        self.lo.copy_from(&self.p.bounds.lower);
        self.lo -= &self.nom.mus[k_tau];
        self.hi.copy_from(&self.p.bounds.upper);
        self.hi -= &self.nom.mus[k_tau];
        let cap = match (self.settings.beta_max, self.p.policy.lyapunov()) {
            (Some(beta_max), Some(v)) => {
                v.gradient(xk, &mut self.vx);
                self.p.model.control_matrix(xk, &mut self.hx);
                self.cap_c.gemv_tr(1.0, &self.hx, &self.vx, 0.0);
                Some((&self.cap_c, beta_max))
            }
            _ => None,
        };
        let prob = MuStarProblem {
            r: &self.r,
            g: &self.adj.g[k_tau],
            lower: &self.lo,
            upper: &self.hi,
            cap,
        };
        self.diag.qp_status = match (&self.r_diag, self.settings.qp) {
            // Diagonal R: the exact solution, without an interior-point solver.
            (Some(rd), QpMethod::Auto) => {
                clamp_with_cap(rd, &prob, &mut self.qp_scratch, &mut self.delta);
                if prob.cap.is_some() {
                    QpStatus::ClampCapped
                } else {
                    QpStatus::Clamp
                }
            }
            _ => solve_qp(&prob, &self.r_inv, &mut self.delta),
        };
        self.mig[k_tau] = self.adj.g[k_tau].dot(&self.delta);
        self.delta_k[k_tau].copy_from(&self.delta);
    }

    /// Backtracking on λ = λ₀ωᵏ ≤ λ_max: each trial re-simulates with u = μ(x) + δμ⋆(τ) on
    /// [τ, τ + λ] until J(λ) − J(0) < armijo·λ·MIG(τ) and β ≤ β_max. Returns (J(λ), λ, β) of the
    /// accepted trial, or `None` (μ is applied). With workers ([`Kle3Settings::threads`]) the
    /// trials run in batches of `threads`, the calling thread taking the longest window of each;
    /// the results are read in the order of λ, as one thread would have produced them. A trial
    /// that the caller's last one already decides ([`Traj::refused_by_reuse`]) is booked on the
    /// caller instead of batched.
    fn line_search_lambda(
        &mut self,
        x: &Vector,
        w_kl: f64,
        j0: f64,
        k_tau: usize,
        mig_tau: f64,
    ) -> Option<(f64, f64, f64)> {
        let h = self.p.h;
        let hold = self.settings.window_control == WindowControl::Hold;
        // The distinct window lengths of λ₀ωⁱ in steps (with their iteration), down to one step.
        let mut cands = std::mem::take(&mut self.ls_candidates);
        cands.clear();
        let mut lambda = self.settings.lambda0.min(self.settings.lambda_max);
        let mut last_steps = 0;
        for it in 1..=self.settings.k_max {
            let steps = ((lambda / self.p.dt).round() as usize).clamp(1, h - k_tau);
            lambda *= self.settings.omega;
            if steps == last_steps {
                continue;
            }
            last_steps = steps;
            cands.push((it, steps));
            if steps == 1 {
                break;
            }
        }
        let n_workers = if cands.len() > 1 {
            self.workers.len().min(cands.len() - 1)
        } else {
            0
        };
        let setup = TrialSetup {
            p: &self.p,
            nom: &self.nom,
            x0: x,
            delta: &self.delta,
            start: k_tau,
            hold,
            beta_cap: self.settings.beta_max,
            kl_weight: w_kl,
            reuse: self.reuse_trials,
        };
        for w in &self.workers[..n_workers] {
            w.begin(&setup, &mut self.coverage);
        }
        let mut accepted = None;
        let mut caller_ran = false;
        let mut i = 0;
        while i < cands.len() && accepted.is_none() {
            // Trials the caller's last one already decides (refused inside their window, and
            // so refused at the same step: [`Traj::refused_by_reuse`]) cost it almost nothing;
            // handed to a worker they would cost a hand-off each. Only the others are batched.
            while i < cands.len()
                && self.reuse_trials
                && caller_ran
                && self.trial.refused_by_reuse(k_tau, cands[i].1)
            {
                let (it, steps) = cands[i];
                let o = self.trial_on_caller(x, w_kl, k_tau, steps, hold, true);
                debug_assert!(o.j == f64::INFINITY);
                accepted = self.consider_trial(it, steps, &o, j0, mig_tau);
                i += 1;
            }
            if i == cands.len() || accepted.is_some() {
                break;
            }
            let batch = (n_workers + 1).min(cands.len() - i);
            // Bit b: the worker b − 1 holds trial i + b.
            let mut posted = 0u64;
            for b in 1..batch {
                if self.workers[b - 1].post(cands[i + b].1) {
                    posted |= 1 << b;
                }
            }
            for (b, &(it, steps)) in cands[i..i + batch].iter().enumerate() {
                let on_worker = posted & (1 << b) != 0;
                if accepted.is_some() {
                    // A longer window was accepted: what is in flight is not waited for.
                    if on_worker {
                        self.workers[b - 1].abandon();
                    }
                    continue;
                }
                let outcome = match on_worker {
                    true => self.workers[b - 1].collect(self.patient_workers),
                    false => None,
                };
                let outcome = outcome.unwrap_or_else(|| {
                    let o = self.trial_on_caller(x, w_kl, k_tau, steps, hold, caller_ran);
                    caller_ran = true;
                    o
                });
                accepted = self.consider_trial(it, steps, &outcome, j0, mig_tau);
            }
            i += batch;
        }
        for w in &self.workers[..n_workers] {
            w.end();
        }
        self.ls_candidates = cands;
        accepted
    }

    /// One trial on the calling thread: a window of `steps` steps from step `k_tau`; `reuse`:
    /// this thread ran a trial of the same line search before (whose shared steps it keeps).
    fn trial_on_caller(
        &mut self,
        x: &Vector,
        w_kl: f64,
        k_tau: usize,
        steps: usize,
        hold: bool,
        reuse: bool,
    ) -> TrialOutcome {
        let window = TrialWindow {
            start: k_tau,
            steps,
            delta: &self.delta,
            hold,
            beta_cap: self.settings.beta_max,
            reuse: self.reuse_trials && reuse,
        };
        self.trial
            .run_trial(&self.p, &mut self.coverage, w_kl, x, window, &self.nom)
    }

    /// Books trial `it` (a window of `steps` steps) and tests it: Some((J(λ), λ, β)) if accepted.
    fn consider_trial(
        &mut self,
        it: usize,
        steps: usize,
        o: &TrialOutcome,
        j0: f64,
        mig_tau: f64,
    ) -> Option<(f64, f64, f64)> {
        self.diag.line_search_iterations = it;
        let st = &mut self.stage_times;
        st.trials += 1;
        st.trial_steps += o.steps;
        // The stage times add up to the cycle's wall time: a worker's KL runs beside it.
        if o.on_caller {
            st.line_search_kl_ns += o.kl_ns;
        } else {
            st.worker_trials += 1;
        }
        let lam = steps as f64 * self.p.dt;
        let beta = o.beta.max(0.0);
        let beta_ok = self.settings.beta_max.is_none_or(|b| beta <= b);
        if o.hit_limit {
            self.limit_refusals += 1;
            st.trials_refused_limit += 1;
        } else if !beta_ok {
            st.trials_refused_beta += 1;
        }
        (o.j.is_finite() && o.j - j0 < self.settings.armijo * lam * mig_tau && beta_ok)
            .then_some((o.j, lam, beta))
    }

    /// Step 9: the window (τ, λ, δμ⋆(τ)) is scheduled and runs to its end before the next plan;
    /// records J(λ), τ, λ, β and the bound βλ.
    fn commit_window(&mut self, t: f64, k_tau: usize, j: f64, lambda: f64, beta: f64) {
        let tau = t + k_tau as f64 * self.p.dt;
        let w = &mut self.win;
        w.u_star.copy_from(&self.nom.mus[k_tau]);
        w.u_star += &self.delta;
        self.p.bounds.clamp(&mut w.u_star);
        w.delta.copy_from(&self.delta);
        w.tau = tau;
        w.lambda = lambda;
        w.beta = beta;
        self.window_active = true;
        let d = &mut self.diag;
        d.j_lambda = j;
        d.tau = tau;
        d.lambda = lambda;
        d.beta = beta;
        d.bound = beta * lambda;
    }
}

/// aᵀb with nalgebra's `dot` bits: for fewer than 8 entries summed as it sums them — from 0, in
/// order — without its loop's set-up (test `the_mig_sum_has_nalgebras_dot_bits`), else by it.
#[inline]
pub(super) fn dot_as_nalgebra(a: &Vector, b: &Vector) -> f64 {
    if a.len() >= 8 {
        return a.dot(b);
    }
    let mut s = 0.0;
    for (x, y) in a.iter().zip(b.iter()) {
        s += x * y;
    }
    s
}

/// [`clamp_solution`] on slices, the box [lower − μ, upper − μ] formed per axis: δᵢ =
/// clamp(−gᵢ/Rᵢᵢ, lowerᵢ − μᵢ, upperᵢ − μᵢ), the same arithmetic (identical bits; test
/// `the_slice_forms_of_mu_star_give_the_vector_forms_bits`).
#[inline]
pub(super) fn clamp_solution_slices(
    r_diag: &[f64],
    g: &[f64],
    lower: &[f64],
    upper: &[f64],
    mu: &[f64],
    delta: &mut [f64],
) {
    for i in 0..delta.len() {
        delta[i] = (-g[i] / r_diag[i]).clamp(lower[i] - mu[i], upper[i] - mu[i]);
    }
}

/// [`saturated_unconstrained`] without a cap on slices: δ = −R⁻¹g (R⁻¹ column-major nu × nu),
/// summed as nalgebra's `gemv(−1, R⁻¹, g, 0)` sums it — δᵢ = −(R⁻¹ᵢ₀g₀), then
/// δᵢ + (−(R⁻¹ᵢⱼgⱼ)) for j = 1.. — and clamped to [lowerᵢ − μᵢ, upperᵢ − μᵢ] (identical bits).
#[inline]
pub(super) fn unconstrained_clamped_slices(
    r_inv: &[f64],
    g: &[f64],
    lower: &[f64],
    upper: &[f64],
    mu: &[f64],
    delta: &mut [f64],
) {
    let nu = delta.len();
    for i in 0..nu {
        let mut d = -r_inv[i] * g[0];
        for j in 1..nu {
            d += -r_inv[j * nu + i] * g[j];
        }
        delta[i] = d.clamp(lower[i] - mu[i], upper[i] - mu[i]);
    }
}
