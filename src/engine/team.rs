//! A fork–join team for the loops of every step (the kick, the pair forces, the gather).
//!
//! A step is three short parallel loops (≈ 0.1–1 ms each at 20 000 discs) and rayon's idle
//! workers go to sleep within microseconds: each loop then waited for a wake-up, measured at
//! ≈ 30 µs here (a loop of 25 µs of work took 42 µs on two threads split in halves). The team's
//! workers spin between loops for `SPIN_S` before parking, the way OpenMP runtimes do, so
//! back-to-back loops start at once. Work is handed out as numbered tasks (fixed chunks), and
//! every result is stored per task: the split never changes a result, whatever the thread count.
//!
//! The size follows `rayon::current_num_threads()` of the calling thread, so `RAYON_NUM_THREADS`,
//! `simulate --threads` and a test's `ThreadPool::install` set it as they set rayon's.

use std::cell::RefCell;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Work items per parallel task: fixed, so reductions have the same shape for any thread count.
pub const CHUNK: usize = 1024;

/// How long an idle worker spins before it parks: far longer than the gaps between a step's
/// loops and between steps, short enough not to compete with other work for long. A neighbour
/// rebuild (≈ 3 ms at 20 000 discs) or a log frame can outlast it; the next loop then wakes it.
const SPIN_S: f64 = 2e-3;

/// The job a run hands to the workers: a task function that lives on the caller's stack.
#[derive(Clone, Copy)]
struct JobRef(*const (dyn Fn(usize) + Sync));
// SAFETY: the pointee is `Sync`, and `Team::run` keeps it alive while any worker may use it.
unsafe impl Send for JobRef {}

/// `active`'s flag: the current job is open to workers.
const OPEN: usize = 1 << (usize::BITS - 1);

struct Shared {
    /// Bumped once per job; idle workers watch it.
    epoch: AtomicUsize,
    job: Mutex<Option<JobRef>>,
    n_tasks: AtomicUsize,
    /// Next task of each thread's block.
    cursor: Vec<AtomicUsize>,
    /// `OPEN` while the job takes workers, plus the number of workers inside it.
    active: AtomicUsize,
    panicked: AtomicBool,
    stop: AtomicBool,
    parked: Mutex<usize>,
    wake: Condvar,
}

pub struct Team {
    shared: Arc<Shared>,
    workers: Vec<JoinHandle<()>>,
}

impl Team {
    /// A team of `threads` threads in all: the caller and `threads − 1` workers.
    fn new(threads: usize) -> Team {
        let threads = threads.max(1);
        let shared = Arc::new(Shared {
            epoch: AtomicUsize::new(0),
            job: Mutex::new(None),
            n_tasks: AtomicUsize::new(0),
            cursor: (0..threads).map(|_| AtomicUsize::new(0)).collect(),
            active: AtomicUsize::new(0),
            panicked: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            parked: Mutex::new(0),
            wake: Condvar::new(),
        });
        let workers = (1..threads)
            .map(|k| {
                let s = shared.clone();
                std::thread::Builder::new()
                    .name(format!("crushdem-team-{k}"))
                    .spawn(move || worker(&s, k))
                    .expect("spawn a team thread")
            })
            .collect();
        Team { shared, workers }
    }

    fn threads(&self) -> usize {
        self.workers.len() + 1
    }

    /// Runs `f(0..n_tasks)`, each task exactly once, on the caller and the workers; returns when
    /// all are done. A panic in a task is re-raised here after every worker has let go of `f`.
    fn run(&self, n_tasks: usize, f: &(dyn Fn(usize) + Sync)) {
        if self.workers.is_empty() || n_tasks <= 1 {
            (0..n_tasks).for_each(f);
            return;
        }
        let s = &*self.shared;
        // SAFETY (lifetime erasure): `f` outlives this call, and this call does not return —
        // not even by unwinding — while a worker is inside the job (`active` counts them, and
        // none enters after the job is closed).
        let job: JobRef = JobRef(unsafe {
            std::mem::transmute::<*const (dyn Fn(usize) + Sync + '_), *const (dyn Fn(usize) + Sync)>(f)
        });
        *s.job.lock().unwrap_or_else(|e| e.into_inner()) = Some(job);
        s.n_tasks.store(n_tasks, Ordering::Relaxed);
        let threads = self.threads();
        for (t, c) in s.cursor.iter().enumerate() {
            c.store(t * n_tasks / threads, Ordering::Relaxed);
        }
        s.active.fetch_or(OPEN, Ordering::Release);
        s.epoch.fetch_add(1, Ordering::Release);
        if *s.parked.lock().unwrap_or_else(|e| e.into_inner()) > 0 {
            s.wake.notify_all();
        }
        let mine = catch_unwind(AssertUnwindSafe(|| work(s, f, 0)));
        // Every task is taken: close the job and wait for the workers still inside it.
        s.active.fetch_and(!OPEN, Ordering::AcqRel);
        let mut spins = 0u32;
        while s.active.load(Ordering::Acquire) != 0 {
            spin(&mut spins);
        }
        *s.job.lock().unwrap_or_else(|e| e.into_inner()) = None;
        if let Err(p) = mine {
            resume_unwind(p);
        }
        if s.panicked.swap(false, Ordering::Relaxed) {
            panic!("a task of the step's parallel loop panicked on a team thread");
        }
    }
}

/// One spin; every 1024th yields the core, so an oversubscribed machine (tests in parallel)
/// still runs whoever holds the work.
#[inline]
fn spin(spins: &mut u32) {
    *spins = spins.wrapping_add(1);
    if (*spins).is_multiple_of(1024) {
        std::thread::yield_now();
    } else {
        std::hint::spin_loop();
    }
}

/// Thread `me` takes the tasks of its own block — a contiguous range, the same every job, so
/// each thread's particles and pairs stay in its own core's cache from one loop to the next —
/// then helps with the others' blocks (a late or descheduled thread delays nobody).
fn work(s: &Shared, f: &(dyn Fn(usize) + Sync), me: usize) {
    let n = s.n_tasks.load(Ordering::Relaxed);
    let threads = s.cursor.len();
    for t in (me..threads).chain(0..me) {
        let end = (t + 1) * n / threads;
        loop {
            let k = s.cursor[t].fetch_add(1, Ordering::Relaxed);
            if k >= end {
                break;
            }
            f(k);
        }
    }
}

fn worker(s: &Shared, me: usize) {
    let mut seen = 0;
    loop {
        // Spin on the epoch, then park.
        let since = Instant::now();
        let mut spins = 0u32;
        while s.epoch.load(Ordering::Acquire) == seen {
            if s.stop.load(Ordering::Relaxed) {
                return;
            }
            spin(&mut spins);
            if spins.is_multiple_of(1024) && since.elapsed().as_secs_f64() > SPIN_S {
                let mut parked = s.parked.lock().unwrap_or_else(|e| e.into_inner());
                *parked += 1;
                while s.epoch.load(Ordering::Acquire) == seen && !s.stop.load(Ordering::Relaxed) {
                    parked =
                        s.wake.wait_timeout(parked, Duration::from_millis(100)).unwrap_or_else(|e| e.into_inner()).0;
                }
                *parked -= 1;
            }
        }
        seen = s.epoch.load(Ordering::Acquire);
        // Enter only an open job; a late worker finds it closed and leaves it alone.
        if s.active.fetch_add(1, Ordering::Acquire) & OPEN != 0 {
            let job = *s.job.lock().unwrap_or_else(|e| e.into_inner());
            if let Some(JobRef(f)) = job {
                // SAFETY: the job is open and this worker is counted: `run` has not returned.
                let f = unsafe { &*f };
                if catch_unwind(AssertUnwindSafe(|| work(s, f, me))).is_err() {
                    s.panicked.store(true, Ordering::Relaxed);
                }
            }
        }
        s.active.fetch_sub(1, Ordering::Release);
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        {
            let _parked = self.shared.parked.lock().unwrap_or_else(|e| e.into_inner());
            self.shared.wake.notify_all();
        }
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

thread_local! {
    static TEAM: RefCell<Option<Team>> = const { RefCell::new(None) };
    static SPLIT_RUNS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// How many `run`s this thread has handed to its team (split over threads), so a test of
/// "the same bits on any thread count" can show that the parallel paths ran at all.
pub fn split_runs() -> u64 {
    SPLIT_RUNS.with(|c| c.get())
}

/// Whether `run(n_tasks, …)` runs every task on the calling thread, in order (one thread, or
/// one task): a caller may then choose a serial algorithm with the same result.
pub fn runs_inline(n_tasks: usize) -> bool {
    rayon::current_num_threads() <= 1 || n_tasks <= 1
}

/// Runs `f(0..n_tasks)` on this thread's team (sized by `rayon::current_num_threads()`).
pub fn run(n_tasks: usize, f: impl Fn(usize) + Sync) {
    let threads = rayon::current_num_threads();
    if runs_inline(n_tasks) {
        (0..n_tasks).for_each(f);
        return;
    }
    TEAM.with(|cell| match cell.try_borrow_mut() {
        Ok(mut team) => {
            SPLIT_RUNS.with(|c| c.set(c.get() + 1));
            if team.as_ref().map(Team::threads) != Some(threads) {
                *team = Some(Team::new(threads));
            }
            team.as_ref().expect("team").run(n_tasks, &f);
        }
        // Called from inside one of this thread's own tasks: run inline.
        Err(_) => (0..n_tasks).for_each(&f),
    });
}

/// Maps `f` over `items` (each item once, in parallel), returning the results in item order.
pub fn map<T: Send, R: Send>(items: Vec<T>, f: impl Fn(usize, T) -> R + Sync) -> Vec<R> {
    let slots: Vec<Mutex<(Option<T>, Option<R>)>> = items.into_iter().map(|t| Mutex::new((Some(t), None))).collect();
    run(slots.len(), |k| {
        let item = slots[k].lock().unwrap_or_else(|e| e.into_inner()).0.take().expect("each task once");
        let r = f(k, item);
        slots[k].lock().unwrap_or_else(|e| e.into_inner()).1 = Some(r);
    });
    slots.into_iter().map(|m| m.into_inner().unwrap_or_else(|e| e.into_inner()).1.expect("every task ran")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_task_runs_once_in_order_of_results_for_any_size() {
        for threads in [1, 2, 3, 8] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                for n in [0usize, 1, 2, 7, 100] {
                    let out = map((0..n).collect(), |k, item: usize| {
                        assert_eq!(k, item);
                        item * item
                    });
                    assert_eq!(out, (0..n).map(|k| k * k).collect::<Vec<_>>());
                }
            });
        }
    }

    #[test]
    fn a_panicking_task_reaches_the_caller_and_the_team_goes_on() {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        pool.install(|| {
            let r = catch_unwind(|| run(64, |k| assert!(k != 40, "task forty")));
            assert!(r.is_err());
            let out = map((0..64).collect(), |_, x: u32| x + 1);
            assert_eq!(out[63], 64);
        });
    }
}
