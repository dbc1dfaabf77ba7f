//! The kernel columns formed by a helper ([`ColumnHelper`]), fed while a rollout runs or all at
//! the end, withdrawn or refused at any point: the same D_KL, q, gradient and partial
//! evaluations bit for bit as [`Coverage::kl`] on one thread.

use super::*;
use crate::plant::Dims;
use std::cell::{Cell, RefCell};

/// What the helper does with its posted jobs.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Behaviour {
    /// Forms every job.
    Forms,
    /// Leaves the job posted as the `k`-th (from 0) unstarted: it is withdrawn when settled.
    Withdraws(usize),
    /// Leaves every job unstarted.
    WithdrawsAll,
    /// Takes no job.
    Refuses,
}

/// A helper on the calling thread: a job is formed when the caller asks whether it is free or
/// settles it (as a worker that has finished it by then), unless it is to be withdrawn.
struct Inline {
    job: RefCell<KernelColumns>,
    behaviour: Behaviour,
    /// The posted job, not settled yet: its number.
    pending: Cell<Option<usize>>,
    posts: Cell<usize>,
    formed: Cell<usize>,
}

impl Inline {
    fn new(cov: &Coverage, behaviour: Behaviour) -> Self {
        Self {
            job: RefCell::new(KernelColumns::new(cov)),
            behaviour,
            pending: Cell::new(None),
            posts: Cell::new(0),
            formed: Cell::new(0),
        }
    }
    fn unstarted(&self, k: usize) -> bool {
        match self.behaviour {
            Behaviour::Withdraws(w) => w == k,
            Behaviour::WithdrawsAll => true,
            _ => false,
        }
    }
    /// Settles the pending job: true if formed (or none), false if withdrawn.
    fn run_pending(&self) -> bool {
        let Some(k) = self.pending.take() else {
            return true;
        };
        if self.unstarted(k) {
            return false;
        }
        self.job.borrow_mut().form();
        self.formed.set(self.formed.get() + 1);
        true
    }
}

impl ColumnHelper for Inline {
    fn free(&self) -> bool {
        match self.pending.get() {
            Some(k) if self.unstarted(k) => false,
            _ => self.run_pending(),
        }
    }
    fn post_columns(&self, fill: &mut dyn FnMut(&mut KernelColumns)) -> bool {
        assert!(
            self.pending.get().is_none(),
            "posted while a job is pending"
        );
        if self.behaviour == Behaviour::Refuses {
            return false;
        }
        fill(&mut self.job.borrow_mut());
        self.pending.set(Some(self.posts.get()));
        self.posts.set(self.posts.get() + 1);
        true
    }
    fn settle(&self) -> bool {
        self.run_pending()
    }
    fn take_columns(&self, take: &mut dyn FnMut(&mut KernelColumns)) {
        assert!(
            self.pending.get().is_none(),
            "columns taken while a job is pending"
        );
        take(&mut self.job.borrow_mut());
    }
}

fn coverage(d: usize, half_width: f64, sigma: f64, seed: u64) -> (Coverage, Vec<Vector>) {
    let names: Vec<String> = (0..d).map(|i| format!("x{i}")).collect();
    let dims = Dims::named(names.clone(), vec!["u".to_string()]);
    let spec: Vec<(&str, f64, f64)> = names
        .iter()
        .map(|n| (n.as_str(), -half_width, half_width))
        .collect();
    let domain = SearchDomain::new(&dims, &spec).unwrap();
    let sigma = Matrix::from_fn(d, d, |i, j| if i == j { sigma } else { 0.0 });
    let (n, h) = (20, 300);
    let mut cov = Coverage::new(&domain, &sigma, n, 40, h, seed, 1e-3).unwrap();
    let p: Vec<f64> = (0..n).map(|j| 1.0 + (j as f64 * 0.7).sin()).collect();
    cov.set_importance(&p).unwrap();
    let path = |k: usize| Vector::from_fn(d, |i, _| 0.6 * ((k as f64) * 0.011 + i as f64).sin());
    for k in 0..40 {
        cov.remember(&path(1000 + k));
    }
    cov.prepare();
    (cov, (0..h).map(path).collect())
}

/// D_KL, q, ∂D/∂v and two partial evaluations, as bits.
fn results(cov: &mut Coverage, v: &[Vector], kl: f64) -> Vec<u64> {
    let mut out = vec![kl.to_bits()];
    out.extend(cov.q().iter().map(|q| q.to_bits()));
    let mut grad = vec![Vector::zeros(v[0].len()); v.len()];
    cov.gradient(v, &mut grad);
    out.extend(grad.iter().flat_map(|g| g.iter().map(|x| x.to_bits())));
    let mut w = v.to_vec();
    for x in &mut w[v.len() / 3..] {
        x.add_scalar_mut(0.01);
    }
    out.push(cov.kl_from(&w, v.len() / 3, v.len() / 3).to_bits());
    out.push(cov.kl_from(&w, 7, 7).to_bits());
    out
}

#[test]
fn kernel_columns_formed_by_a_helper_fed_withdrawn_or_refused_give_the_one_thread_bits() {
    // d = 1 and 2 with kernels of every size; the last with σ so small that most samples'
    // sums underflow and take the shifted path.
    for (d, half_width, sigma) in [(1, 1.0, 0.01), (2, 1.0, 0.05), (1, 3.0, 1e-5)] {
        let (base, v) = coverage(d, half_width, sigma, 11 + d as u64);
        let mut one = base.clone();
        let kl = one.kl(&v);
        let expected = results(&mut one, &v, kl);
        let behaviours = [
            Behaviour::Forms,
            Behaviour::Withdraws(0),
            Behaviour::Withdraws(2),
            Behaviour::Withdraws(4),
            Behaviour::WithdrawsAll,
            Behaviour::Refuses,
        ];
        for behaviour in behaviours {
            // Fed in parts of 64 steps as the rollout does (v_0..v_{to−2} final), and not fed.
            for fed in [true, false] {
                let mut cov = base.clone();
                let helper = Inline::new(&cov, behaviour);
                if fed {
                    cov.begin_feed();
                    for to in (64..v.len()).step_by(64) {
                        cov.feed_columns(&v, to - 1, &helper);
                    }
                }
                let kl = cov.kl_shared(&v, Some(&helper));
                let what = format!("d {d}, σ {sigma}, {behaviour:?}, fed {fed}");
                assert!(
                    results(&mut cov, &v, kl) == expected,
                    "{what}: not the one-thread bits"
                );
                // The helper did take part where it could.
                let (posts, formed) = (helper.posts.get(), helper.formed.get());
                // Every job is settled: formed unless it was to be withdrawn.
                let withdrawn = match behaviour {
                    Behaviour::Withdraws(k) => usize::from(k < posts),
                    Behaviour::WithdrawsAll => posts,
                    Behaviour::Forms | Behaviour::Refuses => 0,
                };
                assert_eq!(
                    formed,
                    posts - withdrawn,
                    "{what}: formed {formed} of {posts}"
                );
                // Fed: one part per offer while the parts are taken, then the last; else one.
                let expected_posts = match (behaviour, fed) {
                    (Behaviour::Refuses, _) => 0,
                    (_, false) => 1,
                    (Behaviour::Forms, true) => 5,
                    (_, true) => 0,
                };
                if expected_posts > 0 || behaviour == Behaviour::Refuses {
                    assert_eq!(posts, expected_posts, "{what}");
                } else {
                    assert!(posts >= 2, "{what}: {posts} parts posted");
                }
            }
        }
    }
}

#[test]
fn the_gradient_scaled_as_it_is_formed_has_the_bits_of_the_gradient_scaled_afterwards() {
    // The adjoint takes w_KL·∂D/∂v in one pass (`Coverage::gradient_scaled` with scale w_KL): each
    // entry must be the unscaled entry times w_KL, rounded once more — as before the scale was
    // folded in. Entries past the points are zeroed.
    for d in [1, 2] {
        let (mut cov, v) = coverage(d, 0.5, 0.2, 3);
        cov.kl(&v);
        let mut once = vec![Vector::zeros(d); v.len()];
        cov.gradient(&v, &mut once);
        let mut scaled = vec![Vector::from_element(d, f64::NAN); v.len() + 2];
        cov.gradient_scaled(&v, &mut scaled, 1000.0);
        for (a, b) in once.iter().zip(&scaled) {
            for (x, y) in a.iter().zip(b.iter()) {
                assert_eq!((x * 1000.0).to_bits(), y.to_bits(), "d = {d}");
            }
        }
        assert!(scaled[v.len()..]
            .iter()
            .all(|g| g.iter().all(|x| *x == 0.0)));
    }
}
