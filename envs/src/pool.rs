//! A tiny pool of persistent worker threads for [`crate::Batch`].
//!
//! One batched step is a few hundred microseconds of physics per thread, so handing work to a
//! thread must cost far less: spawning threads per step, or waking threads that sleep on a
//! condition variable, costs tens of microseconds each time. Workers here spin briefly on an
//! atomic flag after finishing a job (the next step usually arrives within microseconds) and
//! only then park; the calling thread runs one share of the work itself.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::{JoinHandle, Thread};
use std::time::{Duration, Instant};

type Job = Box<dyn FnOnce() + Send + 'static>;

/// How long an idle worker spins before parking.
const SPIN: Duration = Duration::from_micros(200);

struct Worker {
    job: Mutex<Option<Job>>,
    pending: AtomicBool,
    done: AtomicBool,
    panicked: AtomicBool,
    stop: AtomicBool,
}

pub(crate) struct Pool {
    workers: Vec<(Arc<Worker>, Thread)>,
    handles: Vec<JoinHandle<()>>,
}

impl Pool {
    /// A pool with `n` worker threads (the caller is one more).
    pub fn new(n: usize) -> Pool {
        let mut workers = Vec::new();
        let mut handles = Vec::new();
        for i in 0..n {
            let w = Arc::new(Worker {
                job: Mutex::new(None),
                pending: AtomicBool::new(false),
                done: AtomicBool::new(true),
                panicked: AtomicBool::new(false),
                stop: AtomicBool::new(false),
            });
            let mine = w.clone();
            let handle = std::thread::Builder::new()
                .name(format!("dexforge-batch-{i}"))
                .spawn(move || work(&mine))
                .expect("cannot start a batch worker thread");
            workers.push((w, handle.thread().clone()));
            handles.push(handle);
        }
        Pool { workers, handles }
    }

    /// Runs `jobs` on the workers (one each; at most as many as there are workers) and
    /// `local` on the calling thread, and returns when all are done.
    pub fn run<'a>(&self, jobs: Vec<Box<dyn FnOnce() + Send + 'a>>, local: impl FnOnce()) {
        assert!(jobs.len() <= self.workers.len(), "more jobs than workers");
        let used = jobs.len();
        for ((w, thread), job) in self.workers.iter().zip(jobs) {
            // SAFETY: this function does not return before every job it handed out has
            // finished (the wait below runs even if `local` panics, via the guard), so the
            // borrows inside the job outlive its execution.
            let job: Job =
                unsafe { std::mem::transmute::<Box<dyn FnOnce() + Send + 'a>, Job>(job) };
            *w.job.lock().expect("worker mutex") = Some(job);
            w.done.store(false, Ordering::Release);
            w.pending.store(true, Ordering::Release);
            thread.unpark();
        }
        struct Wait<'p>(&'p [(Arc<Worker>, Thread)]);
        impl Drop for Wait<'_> {
            fn drop(&mut self) {
                for (w, _) in self.0 {
                    let start = Instant::now();
                    while !w.done.load(Ordering::Acquire) {
                        if start.elapsed() < SPIN {
                            std::hint::spin_loop();
                        } else {
                            std::thread::yield_now();
                        }
                    }
                }
            }
        }
        let wait = Wait(&self.workers[..used]);
        local();
        drop(wait);
        if self.workers[..used]
            .iter()
            .any(|(w, _)| w.panicked.swap(false, Ordering::AcqRel))
        {
            panic!("a batch worker thread panicked");
        }
    }
}

fn work(w: &Worker) {
    loop {
        let start = Instant::now();
        while !w.pending.load(Ordering::Acquire) {
            if w.stop.load(Ordering::Acquire) {
                return;
            }
            if start.elapsed() < SPIN {
                std::hint::spin_loop();
            } else {
                std::thread::park_timeout(Duration::from_millis(50));
            }
        }
        w.pending.store(false, Ordering::Release);
        let job = w.job.lock().expect("worker mutex").take();
        if let Some(job) = job {
            if catch_unwind(AssertUnwindSafe(job)).is_err() {
                w.panicked.store(true, Ordering::Release);
            }
        }
        w.done.store(true, Ordering::Release);
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        for (w, t) in &self.workers {
            w.stop.store(true, Ordering::Release);
            t.unpark();
        }
        for h in self.handles.drain(..) {
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Pool;

    #[test]
    fn jobs_see_and_mutate_borrowed_data() {
        let pool = Pool::new(3);
        let mut parts = vec![vec![0u64; 10]; 4];
        for round in 1..=50u64 {
            let (first, rest) = parts.split_first_mut().unwrap();
            let jobs: Vec<Box<dyn FnOnce() + Send + '_>> = rest
                .iter_mut()
                .map(|p| {
                    Box::new(move || p.iter_mut().for_each(|x| *x += round))
                        as Box<dyn FnOnce() + Send>
                })
                .collect();
            pool.run(jobs, || first.iter_mut().for_each(|x| *x += round));
        }
        assert!(parts.iter().flatten().all(|&x| x == 50 * 51 / 2));
    }
}
