//! A thread that runs λ line-search trials next to the calling one
//! ([`crate::explore::Kle3Settings::threads`]), and chunks of the model Jacobians of the
//! adjoint ([`crate::explore::adjoint::JacobianFeed`]).
//!
//! Each worker owns what a trial writes (its trajectory, a copy of the coverage's trial inputs,
//! the prefix of the nominal trajectory it starts from) and receives the problem as an `Arc`
//! for the length of one line search. A trial is a pure function of the cycle's data, so a
//! worker's J(λ) is bit for bit the calling thread's; the line search still reads the results in
//! the order of λ and stops at the first accepted one.
//!
//! Hand-off: the worker is woken (`unpark`) when a planning cycle begins and spins while it is
//! awake, so that a posted trial starts within a fraction of a microsecond (a parked thread takes
//! tens of microseconds to wake: `core/examples/handoff_latency.rs`); it parks again when the
//! cycle ends. A trial the worker has not claimed yet is taken back and run by the caller, so a
//! slow or absent worker never makes the line search wait longer than running it alone.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;

use crate::explore::adjoint::JacobianTable;
use crate::explore::coverage::{ColumnHelper, Coverage, KernelColumns};
use crate::explore::rollout::{Problem, Traj, TrialOutcome, TrialWindow};
use crate::linalg::Vector;

/// Nothing posted (or the last result has been read).
const IDLE: u8 = 0;
/// A trial is posted and not claimed.
const POSTED: u8 = 1;
/// The worker is running the posted trial.
const CLAIMED: u8 = 2;
/// The result is in the slot.
const DONE: u8 = 3;
/// A trial panicked on the worker (a model or policy panicked): the worker has ended, and every
/// later trial runs on the caller (where the same panic reaches the caller, as without workers).
const DEAD: u8 = 4;

/// What the posted job is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Job {
    /// A line-search trial (the window's `steps`).
    Trial,
    /// The adjoint's Jacobians of `jac.from..jac.to`, at the points copied into `nom`.
    Jacobians,
    /// Kernel columns of the nominal rollout's D_KL ([`KernelColumns`]).
    Columns,
}

/// The cycle data of one line search and the worker's own trial state.
struct Slot {
    job: Job,
    /// The Jacobians of a [`Job::Jacobians`].
    jac: JacobianTable,
    /// The inputs and columns of a [`Job::Columns`].
    columns: KernelColumns,
    /// The problem, held only for the length of a line search.
    p: Option<Arc<Problem>>,
    cov: Coverage,
    /// Holds only what a trial reads of the nominal trajectory ([`Traj::copy_prefix_from`]),
    /// or a Jacobian job of its steps ([`Traj::copy_steps_from`]).
    nom: Traj,
    traj: Traj,
    x0: Vector,
    delta: Vector,
    start: usize,
    hold: bool,
    beta_cap: Option<f64>,
    kl_weight: f64,
    /// Whether `traj` ran a trial of this line search (it may then keep that trial's steps).
    ran: bool,
    /// Whether keeping them is allowed ([`TrialSetup::reuse`]).
    reuse: bool,
    /// The posted trial's window length (steps), and its result.
    steps: usize,
    outcome: Option<TrialOutcome>,
}

impl Slot {
    fn run(&mut self) {
        if self.job == Job::Columns {
            return self.columns.form();
        }
        let Some(p) = self.p.as_deref() else {
            return;
        };
        if self.job == Job::Jacobians {
            let (from, to) = (self.jac.from, self.jac.to);
            return self.jac.fill(p, &self.nom, from, to);
        }
        let window = TrialWindow {
            start: self.start,
            steps: self.steps,
            delta: &self.delta,
            hold: self.hold,
            beta_cap: self.beta_cap,
            reuse: self.reuse && self.ran,
        };
        let mut outcome = self.traj.run_trial(
            p,
            &mut self.cov,
            self.kl_weight,
            &self.x0,
            window,
            &self.nom,
        );
        self.ran = true;
        outcome.on_caller = false;
        self.outcome = Some(outcome);
    }
}

/// The flags on their own cache lines, the slot on the heap: the caller spins on `state` while
/// the worker writes its trajectory.
#[repr(align(128))]
struct Shared {
    state: AtomicU8,
    /// A planning cycle is running: spin instead of parking.
    awake: AtomicBool,
    quit: AtomicBool,
    /// The line search has ended while the worker ran an abandoned trial: drop the problem
    /// after it.
    release: AtomicBool,
    slot: Mutex<Box<Slot>>,
}

impl Shared {
    fn slot(&self) -> MutexGuard<'_, Box<Slot>> {
        // A panic inside a trial leaves the worker DEAD and is never read past.
        self.slot.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// One worker thread of the λ line search.
pub(crate) struct TrialWorker {
    shared: Arc<Shared>,
    handle: Option<JoinHandle<()>>,
}

/// The line search's fixed data for the workers: what every trial of it shares.
pub(crate) struct TrialSetup<'a> {
    pub p: &'a Arc<Problem>,
    pub nom: &'a Traj,
    pub x0: &'a Vector,
    pub delta: &'a Vector,
    pub start: usize,
    pub hold: bool,
    pub beta_cap: Option<f64>,
    pub kl_weight: f64,
    /// Whether a trial may keep the previous trial's shared steps (false only in a test).
    pub reuse: bool,
}

impl TrialWorker {
    /// A worker for trials of `p` with coverage `cov` (copied once for its sizes) and search
    /// domain dimension `d`; `None` if the thread cannot be started (the caller then runs
    /// every trial itself).
    pub fn spawn(p: &Problem, cov: &Coverage, d: usize) -> Option<Self> {
        let slot = Slot {
            job: Job::Trial,
            jac: JacobianTable::new(p),
            columns: KernelColumns::new(cov),
            p: None,
            cov: cov.clone(),
            nom: Traj::new(p, d),
            traj: Traj::new(p, d),
            x0: Vector::zeros(p.nx),
            delta: Vector::zeros(p.nu),
            start: 0,
            hold: false,
            beta_cap: None,
            kl_weight: 0.0,
            ran: false,
            reuse: true,
            steps: 0,
            outcome: None,
        };
        let shared = Arc::new(Shared {
            state: AtomicU8::new(IDLE),
            awake: AtomicBool::new(false),
            quit: AtomicBool::new(false),
            release: AtomicBool::new(false),
            slot: Mutex::new(Box::new(slot)),
        });
        let s = Arc::clone(&shared);
        let handle = std::thread::Builder::new()
            .name("kle3-trials".into())
            .spawn(move || work(&s))
            .ok()?;
        Some(Self {
            shared,
            handle: Some(handle),
        })
    }

    /// `n` workers ([`Self::spawn`]); fewer if threads cannot be started.
    pub fn spawn_n(n: usize, p: &Problem, cov: &Coverage, d: usize) -> Vec<Self> {
        (0..n).filter_map(|_| Self::spawn(p, cov, d)).collect()
    }

    /// A planning cycle begins: the worker stops parking and spins until [`Self::rest`].
    pub fn wake(&self) {
        self.shared.awake.store(true, Ordering::Release);
        if let Some(h) = &self.handle {
            h.thread().unpark();
        }
    }

    /// The planning cycle has ended: the worker parks.
    pub fn rest(&self) {
        self.shared.awake.store(false, Ordering::Release);
    }

    /// Hands the worker one line search's data (the coverage's trial inputs for its `start`,
    /// the nominal prefix, δ, the window's rules, the problem). Call with no trial posted.
    pub fn begin(&self, setup: &TrialSetup<'_>, cov: &mut Coverage) {
        if self.dead() {
            return;
        }
        // Waits for an abandoned trial of the last line search, if one still runs.
        let mut s = self.shared.slot();
        self.shared.release.store(false, Ordering::Release);
        if self.shared.state.load(Ordering::Acquire) == DEAD {
            return;
        }
        self.shared.state.store(IDLE, Ordering::Release);
        s.job = Job::Trial;
        s.p = Some(Arc::clone(setup.p));
        s.cov.copy_trial_inputs_from(cov, setup.start);
        s.nom
            .copy_prefix_from(setup.nom, setup.start, setup.p.barrier_weight > 0.0);
        s.x0.copy_from(setup.x0);
        s.delta.copy_from(setup.delta);
        s.start = setup.start;
        s.hold = setup.hold;
        s.beta_cap = setup.beta_cap;
        s.kl_weight = setup.kl_weight;
        s.ran = false;
        s.reuse = setup.reuse;
        s.outcome = None;
    }

    /// Releases the problem at the end of a line search, at once or (a trial abandoned by
    /// [`Self::abandon`] still running) when that trial ends.
    pub fn end(&self) {
        match self.shared.slot.try_lock() {
            Ok(mut s) => s.p = None,
            Err(std::sync::TryLockError::Poisoned(e)) => e.into_inner().p = None,
            Err(std::sync::TryLockError::WouldBlock) => {
                self.shared.release.store(true, Ordering::Release)
            }
        }
    }

    /// Releases the problem now, waiting for a trial still running.
    pub fn end_wait(&self) {
        self.shared.slot().p = None;
    }

    /// The posted trial is not needed (a longer window was accepted): withdrawn if the worker
    /// has not started it, else left to finish on its own (its result is never read).
    pub fn abandon(&self) {
        let _ =
            self.shared
                .state
                .compare_exchange(POSTED, IDLE, Ordering::AcqRel, Ordering::Acquire);
    }

    fn dead(&self) -> bool {
        self.shared.state.load(Ordering::Acquire) == DEAD
    }

    /// Posts the trial with a window of `steps` steps; false if the worker has ended (run it
    /// on the caller).
    pub fn post(&self, steps: usize) -> bool {
        if self.dead() {
            return false;
        }
        {
            let mut s = self.shared.slot();
            s.steps = steps;
            s.outcome = None;
        }
        self.shared.state.store(POSTED, Ordering::Release);
        true
    }

    /// The posted trial's result: `None` if the worker had not started it (it is withdrawn; the
    /// caller runs it) or it panicked there; otherwise waits for it. `patient`: wait also for a
    /// trial not started yet (tests).
    pub fn collect(&self, patient: bool) -> Option<TrialOutcome> {
        if !self.finish(patient) {
            return None;
        }
        let outcome = self.shared.slot().outcome.take();
        self.shared.state.store(IDLE, Ordering::Release);
        outcome
    }

    /// Whether the worker can take a job now: it is not running one and has not ended.
    pub fn free(&self) -> bool {
        matches!(self.shared.state.load(Ordering::Acquire), IDLE | DONE)
    }

    /// Waits until the worker is [`Self::free`]: false if it has ended (tests' patient mode).
    pub fn wait_free(&self) -> bool {
        loop {
            match self.shared.state.load(Ordering::Acquire) {
                IDLE | DONE => return true,
                DEAD => return false,
                _ => std::thread::yield_now(),
            }
        }
    }

    /// Posts the adjoint's Jacobians of steps `from..to` of the nominal trajectory `t` (their
    /// points copied here; the table keeps the steps of earlier chunks); false if the worker
    /// has ended. Call only when [`Self::free`], outside a line search.
    pub fn post_jacobians(&self, p: &Arc<Problem>, t: &Traj, from: usize, to: usize) -> bool {
        {
            let mut s = self.shared.slot();
            if self.dead() {
                return false;
            }
            s.job = Job::Jacobians;
            if s.p.as_ref().is_none_or(|q| !Arc::ptr_eq(q, p)) {
                s.p = Some(Arc::clone(p));
            }
            s.nom.copy_steps_from(t, p, from, to);
            (s.jac.from, s.jac.to) = (from, to);
        }
        self.shared.state.store(POSTED, Ordering::Release);
        true
    }

    /// Waits for the posted job (a trial, or the last chunk of Jacobians): true when it is done;
    /// false if the worker had not started it (withdrawn: run it on the caller) or it panicked.
    /// `patient`: wait also for a job not started yet (tests).
    pub fn finish(&self, patient: bool) -> bool {
        let withdrawn = !patient
            && self
                .shared
                .state
                .compare_exchange(POSTED, IDLE, Ordering::AcqRel, Ordering::Acquire)
                .is_ok();
        !withdrawn && self.wait_done()
    }

    /// The worker's Jacobian table, to read the chunks it has done. Call only when it runs no
    /// job (its chunks are done or withdrawn).
    pub fn jacobian_table(&self) -> JacobianGuard<'_> {
        JacobianGuard(self.shared.slot())
    }

    /// Waits for the posted job: true when it is done, false if it panicked.
    fn wait_done(&self) -> bool {
        let mut spins = 0u32;
        loop {
            match self.shared.state.load(Ordering::Acquire) {
                DONE => return true,
                DEAD => return false,
                _ => {
                    spins = spins.saturating_add(1);
                    // Spin briefly; on a machine with fewer free cores than threads, give the
                    // worker the core.
                    if spins < 1 << 14 {
                        std::hint::spin_loop();
                    } else {
                        std::thread::yield_now();
                    }
                }
            }
        }
    }
}

/// A worker as the [`ColumnHelper`] of the nominal rollout's D_KL; `patient` (tests): it is
/// waited for even when it has not started the job.
pub(crate) struct ColumnWorker<'a> {
    pub worker: &'a TrialWorker,
    pub patient: bool,
}

impl ColumnHelper for ColumnWorker<'_> {
    fn free(&self) -> bool {
        self.worker.free()
    }

    fn post_columns(&self, fill: &mut dyn FnMut(&mut KernelColumns)) -> bool {
        let w = self.worker;
        if !w.free() {
            return false;
        }
        {
            let mut s = w.shared.slot();
            if w.dead() {
                return false;
            }
            s.job = Job::Columns;
            fill(&mut s.columns);
        }
        w.shared.state.store(POSTED, Ordering::Release);
        true
    }

    fn settle(&self) -> bool {
        self.worker.finish(self.patient)
    }

    fn take_columns(&self, take: &mut dyn FnMut(&mut KernelColumns)) {
        take(&mut self.worker.shared.slot().columns);
    }
}

/// A worker's Jacobian table ([`TrialWorker::jacobian_table`]), locked while it is read.
pub(crate) struct JacobianGuard<'a>(MutexGuard<'a, Box<Slot>>);

impl std::ops::Deref for JacobianGuard<'_> {
    type Target = JacobianTable;
    fn deref(&self) -> &JacobianTable {
        &self.0.jac
    }
}

impl Drop for TrialWorker {
    fn drop(&mut self) {
        self.shared.quit.store(true, Ordering::Release);
        if let Some(h) = self.handle.take() {
            h.thread().unpark();
            let _ = h.join();
        }
    }
}

/// How long a worker keeps spinning (yielding its core to anything else runnable) after a
/// planning cycle ends before it parks \[ms\]: a control loop that plans more often than this
/// finds it running. Parked between cycles, the worker woke too late for half of the line
/// search on the cart experiment (median 2 of its 4 trials claimed, measured on this project's
/// 2-core virtual machine), so a loop that plans every period holds the worker's core.
const LINGER_MS: u64 = 20;

/// The worker's loop: spin and claim posted trials while a cycle plans; between cycles yield
/// the core for up to [`LINGER_MS`], then park.
fn work(s: &Shared) {
    let mut idle_spins = 0u32;
    loop {
        if s.quit.load(Ordering::Acquire) {
            return;
        }
        if !s.awake.load(Ordering::Acquire) {
            let rested = std::time::Instant::now();
            while !s.awake.load(Ordering::Acquire) && !s.quit.load(Ordering::Acquire) {
                if rested.elapsed() > std::time::Duration::from_millis(LINGER_MS) {
                    std::thread::park();
                    break;
                }
                std::thread::yield_now();
            }
            idle_spins = 0;
            continue;
        }
        if s.state
            .compare_exchange(POSTED, CLAIMED, Ordering::AcqRel, Ordering::Acquire)
            .is_ok()
        {
            let ran = catch_unwind(AssertUnwindSafe(|| {
                let mut slot = s.slot();
                slot.run();
                if s.release.swap(false, Ordering::AcqRel) {
                    slot.p = None;
                }
                // Under the lock: whoever takes the slot next sees the trial finished.
                s.state.store(DONE, Ordering::Release);
            }));
            if ran.is_err() {
                s.state.store(DEAD, Ordering::Release);
                return;
            }
            idle_spins = 0;
        } else {
            idle_spins = idle_spins.saturating_add(1);
            if idle_spins < 1 << 14 {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
    }
}
