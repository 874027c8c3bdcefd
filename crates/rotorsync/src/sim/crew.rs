//! The threads that step a team in parallel: a fixed crew of workers that
//! wait for each phase of a step by spinning briefly before they sleep, the
//! calling thread taking part as member 0, and the chunks of a phase handed
//! out so that each member works on the same agents step after step.
//!
//! Why not rayon's pool: a rayon worker that finds no work goes to sleep
//! after a few rounds, and waking it (a futex, an inter-processor interrupt
//! to a halted virtual CPU) costs tens of microseconds on the machines this
//! was measured on — as much as the whole phase of a 1 000-agent step. A
//! step has two or three phases, so the team never got faster on two
//! threads (`docs/performance.md`, "Multi-core stepping"). Here a waiting
//! member spins (for up to [`SPIN_TIME`]) before it
//! parks, so back-to-back phases cost a cache-line hand-over; and work
//! stealing in rayon sends an agent to whichever thread is free, so its
//! few kilobytes of state move between the cores' caches at every phase,
//! where [`Chunks`] gives each member its own block of chunks and lets it
//! take from another's only when its own are done.
//!
//! The protocol (all in this file):
//!
//! * [`Crew::run`] writes the job and resets the chunk cursors, then opens
//!   a new epoch on the `gate` word (`epoch << 32 | CLOSED | joined`). A
//!   worker that sees an open gate of a new epoch joins it (a
//!   compare-and-swap that counts it in), runs the job with its index, and
//!   counts itself done. When the calling thread has run its own part (by
//!   then every chunk is claimed: it claims until none is left), it closes
//!   the gate and waits only for the workers that joined. A worker that
//!   was not running (its core taken by another process) misses the job
//!   and the caller has done its chunks: nobody waits for a thread the
//!   operating system has not scheduled, which is what makes a spinning
//!   crew collapse on a loaded machine.
//! * The job is written only while no worker can read it: a worker reads it
//!   after joining an open gate, and `run` returns (or writes the next job)
//!   only after the gate is closed and every joined worker is done, so the
//!   job (and what it borrows) outlives every use.
//! * A worker about to park announces it (`parked`, sequentially
//!   consistent) and checks the gate again; `run` checks the flags after
//!   opening the gate: one of the two sees the other, so no wake-up is
//!   lost (`unpark` before `park` makes `park` return at once).
//! * A panic in a job is caught on the worker, the worker still counted
//!   done, and the panic raised again on the calling thread after every
//!   joined worker has finished; a panic in the caller's own part also
//!   closes the gate and waits for the joined workers before it unwinds.

use std::any::Any;
use std::cell::UnsafeCell;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::{JoinHandle, Thread};
use std::time::{Duration, Instant};

/// Spins a waiting member makes between looks at the clock.
const SPIN: u32 = 1 << 10;

/// How long a waiting worker spins without yielding (the gap between two
/// phases of a step is shorter); after it, it yields between rounds of
/// spinning (another process that wants the core gets it) until
/// [`SPIN_TIME`].
const PURE_SPIN: Duration = Duration::from_micros(50);

/// The gate's closed bit; below it, the count of workers that joined.
const CLOSED: u64 = 1 << 31;

/// How long a waiting worker stays awake (spinning) before it parks: longer than the serial work between two phases of a step (the
/// trace row of a 1 000-agent team is about a millisecond), short enough that
/// an idle simulation costs nothing.
pub const SPIN_TIME: Duration = Duration::from_micros(500);

/// A job, as stored while it runs (its borrows' lifetime erased): run once
/// by each member.
type Job = dyn Fn(&Member<'_>) + Sync;

/// What a member of a running job knows: its index and the job's chunks.
pub struct Member<'a> {
    index: usize,
    chunks: &'a Chunks,
}

impl Member<'_> {
    /// The member's index, `0..threads` (0: the calling thread).
    #[inline]
    pub fn index(&self) -> usize {
        self.index
    }

    /// The next chunk for this member: its own chunks in order, then the
    /// others' from their ends; `None` when all are taken. Every chunk
    /// index `0..chunks` of the job is handed out exactly once.
    #[inline]
    pub fn claim(&self) -> Option<usize> {
        self.chunks.claim(self.index)
    }
}

/// A value on a cache line of its own (no false sharing between members).
#[repr(align(128))]
#[derive(Debug, Default)]
struct Padded<T>(T);

struct Shared {
    /// `epoch << 32 | CLOSED | joined` (module documentation).
    gate: AtomicU64,
    /// Written by [`Crew::run`] only while no worker can read it (see the
    /// module documentation); read by a worker after it joined.
    job: UnsafeCell<*const Job>,
    /// Joined workers that have finished the current job.
    done: AtomicUsize,
    stop: AtomicBool,
    /// Workers that have started (their start-up is over).
    ready: AtomicUsize,
    /// Per worker: about to park or parked.
    parked: Vec<Padded<AtomicBool>>,
    /// The first panic of a worker in the current job.
    panic: Mutex<Option<Box<dyn Any + Send>>>,
    /// The chunk cursors of the current job.
    chunks: Chunks,
}

// SAFETY: `job` is only accessed under the protocol of the module
// documentation (one writer while no reader can run; readers after an
// acquire of the epoch that published it); everything else is atomic or
// locked. The pointee is `Sync`.
unsafe impl Sync for Shared {}
// SAFETY: as above; the raw pointer is only dereferenced under the protocol.
unsafe impl Send for Shared {}

/// A crew of `threads` members: the calling thread and `threads − 1`
/// workers, started at construction and stopped when the crew is dropped.
pub struct Crew {
    shared: Arc<Shared>,
    workers: Vec<(JoinHandle<()>, Thread)>,
}

impl std::fmt::Debug for Crew {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Crew")
            .field("threads", &self.threads())
            .finish()
    }
}

impl Crew {
    /// A crew of `threads ≥ 1` members (`threads − 1` new threads).
    ///
    /// # Errors
    /// The error of the operating system if a thread cannot be started.
    pub fn new(threads: usize) -> std::io::Result<Crew> {
        let threads = threads.max(1);
        let shared = Arc::new(Shared {
            gate: AtomicU64::new(CLOSED),
            job: UnsafeCell::new(std::ptr::null::<fn(&Member<'_>)>() as *const Job),
            done: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
            ready: AtomicUsize::new(0),
            parked: (1..threads).map(|_| Padded::default()).collect(),
            panic: Mutex::new(None),
            chunks: Chunks::new(threads),
        });
        let mut crew = Crew {
            shared,
            workers: Vec::with_capacity(threads - 1),
        };
        for k in 1..threads {
            let shared = Arc::clone(&crew.shared);
            // On an error the crew built so far is dropped: its workers stop.
            let handle = std::thread::Builder::new()
                .name(format!("rotorsync-step-{k}"))
                .spawn(move || worker(&shared, k))?;
            let thread = handle.thread().clone();
            crew.workers.push((handle, thread));
        }
        // Until every worker runs its loop: what a thread does once when it
        // starts (its own allocations among it) is over when this returns,
        // not in the middle of a run.
        while crew.shared.ready.load(Ordering::Acquire) < threads - 1 {
            std::thread::yield_now();
        }
        Ok(crew)
    }

    /// Members, the calling thread included.
    pub fn threads(&self) -> usize {
        self.workers.len() + 1
    }

    /// Runs `job` once on every member (member 0 on the calling thread)
    /// with `chunks` chunks to claim ([`Member::claim`]); returns when
    /// every member has finished. A panic of any member is raised here,
    /// after all have finished.
    pub fn run<'a>(&mut self, chunks: usize, job: &'a (dyn Fn(&Member<'_>) + Sync + 'a)) {
        let sh = &*self.shared;
        sh.chunks.reset(chunks);
        let me = Member {
            index: 0,
            chunks: &sh.chunks,
        };
        if self.workers.is_empty() {
            job(&me);
            return;
        }
        // SAFETY: no worker reads `job` now: the gate is closed (the
        // previous `run` closed it and waited for the workers that joined).
        // The lifetime is erased for the pointer's storage only; `Wait`
        // below keeps this call from returning (or unwinding) before every
        // worker that joined is done with it.
        unsafe {
            *sh.job.get() =
                std::mem::transmute::<*const (dyn Fn(&Member<'_>) + Sync + 'a), *const Job>(job);
        }
        sh.done.store(0, Ordering::Relaxed);
        let epoch = (sh.gate.load(Ordering::Relaxed) >> 32).wrapping_add(1) & 0xffff_ffff;
        sh.gate.store(epoch << 32, Ordering::SeqCst);
        for ((_, thread), parked) in self.workers.iter().zip(&sh.parked) {
            if parked.0.load(Ordering::SeqCst) {
                thread.unpark();
            }
        }
        let wait = Wait(sh);
        job(&me);
        drop(wait);
        let panic = sh.panic.lock().map(|mut p| p.take());
        if let Ok(Some(p)) = panic {
            resume_unwind(p);
        }
    }
}

/// Closes the gate and waits (in its drop, also while unwinding) until
/// every worker that joined the current job has finished it.
struct Wait<'a>(&'a Shared);

impl Drop for Wait<'_> {
    fn drop(&mut self) {
        let joined = (self.0.gate.fetch_or(CLOSED, Ordering::AcqRel) & (CLOSED - 1)) as usize;
        // Spin (a yield would hand the core to any other process for a whole
        // time slice: these workers are running), and only yield once a
        // member is clearly held up.
        let mut spins = 0_u32;
        let mut since: Option<Instant> = None;
        while self.0.done.load(Ordering::Acquire) != joined {
            std::hint::spin_loop();
            spins += 1;
            if spins >= SPIN {
                spins = 0;
                if since.get_or_insert_with(Instant::now).elapsed() > SPIN_TIME {
                    std::thread::yield_now();
                }
            }
        }
    }
}

impl Drop for Crew {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        for (handle, thread) in self.workers.drain(..) {
            thread.unpark();
            // A worker's panics are caught in it: joining cannot fail.
            let _ = handle.join();
        }
    }
}

/// Worker `k`'s loop: wait for an open gate of a new epoch, join, run the
/// job, report.
fn worker(sh: &Shared, k: usize) {
    let _ = Instant::now();
    sh.ready.fetch_add(1, Ordering::Release);
    let mut seen = 0_u64;
    loop {
        let mut spins = 0_u32;
        let mut since: Option<Instant> = None;
        loop {
            if sh.stop.load(Ordering::Acquire) {
                return;
            }
            let g = sh.gate.load(Ordering::Acquire);
            let epoch = g >> 32;
            if epoch != seen {
                if g & CLOSED != 0 {
                    seen = epoch; // missed it: the caller has done its chunks
                } else if sh
                    .gate
                    .compare_exchange_weak(g, g + 1, Ordering::AcqRel, Ordering::Relaxed)
                    .is_ok()
                {
                    seen = epoch;
                    break;
                }
                continue;
            }
            std::hint::spin_loop();
            spins += 1;
            if spins < SPIN {
                continue;
            }
            spins = 0;
            let waited = since.get_or_insert_with(Instant::now).elapsed();
            if waited < PURE_SPIN {
                continue;
            }
            if waited < SPIN_TIME {
                std::thread::yield_now();
                continue;
            }
            let parked = &sh.parked[k - 1].0;
            parked.store(true, Ordering::SeqCst);
            let g = sh.gate.load(Ordering::SeqCst);
            let fresh = g >> 32 != seen && g & CLOSED == 0;
            if !fresh && !sh.stop.load(Ordering::SeqCst) {
                std::thread::park();
            }
            parked.store(false, Ordering::SeqCst);
            since = None;
        }
        // SAFETY: this worker joined an open gate, which was opened after
        // `job` was written (release/acquire through `gate`); `run` does not
        // return, nor write `job` again, before `done` counts this worker.
        let job = unsafe { &**sh.job.get() };
        let me = Member {
            index: k,
            chunks: &sh.chunks,
        };
        if let Err(p) = catch_unwind(AssertUnwindSafe(|| job(&me)))
            && let Ok(mut slot) = sh.panic.lock()
        {
            slot.get_or_insert(p);
        }
        sh.done.fetch_add(1, Ordering::Release);
    }
}

/// The chunk cursors of a job: member k owns the chunks
/// `[k·c/T, (k+1)·c/T)` of `c` chunks, takes them from the front and, once
/// they are gone, takes the others' from their backs. Each cursor is one
/// word `front << 32 | back`, changed by compare-and-swap, so a chunk is
/// handed out once.
struct Chunks {
    cursors: Vec<Padded<AtomicU64>>,
}

impl Chunks {
    fn new(threads: usize) -> Self {
        Chunks {
            cursors: (0..threads).map(|_| Padded::default()).collect(),
        }
    }

    /// Sets the cursors for `c` chunks (no member is claiming).
    fn reset(&self, c: usize) {
        let c = u32::try_from(c).expect("fewer than 2^32 chunks");
        let t = self.cursors.len() as u64;
        for (k, cur) in self.cursors.iter().enumerate() {
            let lo = (k as u64 * u64::from(c)) / t;
            let hi = ((k as u64 + 1) * u64::from(c)) / t;
            cur.0.store((lo << 32) | hi, Ordering::Relaxed);
        }
    }

    #[inline]
    fn claim(&self, k: usize) -> Option<usize> {
        let own = &self.cursors[k].0;
        let mut w = own.load(Ordering::Relaxed);
        loop {
            let (front, back) = (w >> 32, w & 0xffff_ffff);
            if front >= back {
                break;
            }
            match own.compare_exchange_weak(w, w + (1 << 32), Ordering::AcqRel, Ordering::Relaxed) {
                Ok(_) => return Some(front as usize),
                Err(now) => w = now,
            }
        }
        let t = self.cursors.len();
        for j in (k + 1..t).chain(0..k) {
            let other = &self.cursors[j].0;
            let mut w = other.load(Ordering::Relaxed);
            loop {
                let (front, back) = (w >> 32, w & 0xffff_ffff);
                if front >= back {
                    break;
                }
                match other.compare_exchange_weak(w, w - 1, Ordering::AcqRel, Ordering::Relaxed) {
                    Ok(_) => return Some(back as usize - 1),
                    Err(now) => w = now,
                }
            }
        }
        None
    }
}

/// A slice that the members of a job write in disjoint chunks.
pub struct Disjoint<'a, T> {
    ptr: *mut T,
    len: usize,
    _borrow: std::marker::PhantomData<&'a mut [T]>,
}

// SAFETY: it hands out `&mut [T]` to disjoint ranges only (the contract of
// `get`), so sharing it between threads is sharing `&mut` parts of a slice
// of `Send` values.
unsafe impl<T: Send> Sync for Disjoint<'_, T> {}

impl<'a, T> Disjoint<'a, T> {
    /// Borrows `s` for the job.
    pub fn new(s: &'a mut [T]) -> Self {
        Disjoint {
            ptr: s.as_mut_ptr(),
            len: s.len(),
            _borrow: std::marker::PhantomData,
        }
    }

    /// The elements `range` of the slice.
    ///
    /// # Safety
    /// No two live results may overlap: call it only for a chunk claimed
    /// by this member ([`Crew::claim`]: each chunk once per job), once per
    /// chunk, with chunk ranges that do not overlap.
    #[inline]
    #[allow(clippy::mut_from_ref)] // the point: disjoint `&mut` from a shared handle
    pub unsafe fn get(&self, range: std::ops::Range<usize>) -> &mut [T] {
        assert!(range.start <= range.end && range.end <= self.len);
        // SAFETY: in bounds (checked); disjoint from every other live result
        // by the caller's contract; the borrow of the slice outlives `self`.
        unsafe {
            std::slice::from_raw_parts_mut(self.ptr.add(range.start), range.end - range.start)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicU32;

    #[test]
    fn every_chunk_claimed_exactly_once_per_job() {
        for threads in 1..=4 {
            let mut crew = Crew::new(threads).unwrap();
            for chunks in [0, 1, 2, 3, 7, 64, 1000] {
                for _ in 0..20 {
                    let hits: Vec<AtomicU32> = (0..chunks).map(|_| AtomicU32::new(0)).collect();
                    let by: Vec<AtomicUsize> = (0..chunks).map(|_| AtomicUsize::new(0)).collect();
                    crew.run(chunks, &|m| {
                        while let Some(c) = m.claim() {
                            hits[c].fetch_add(1, Ordering::Relaxed);
                            by[c].store(m.index(), Ordering::Relaxed);
                        }
                    });
                    assert!(hits.iter().all(|h| h.load(Ordering::Relaxed) == 1));
                    assert!(by.iter().all(|b| b.load(Ordering::Relaxed) < threads));
                }
            }
        }
    }

    /// Member 0 waits (up to a second) in its part until member 1 has
    /// joined: a worker is only counted in if it joins.
    fn await_member_1(joined: &AtomicU32) {
        let t0 = Instant::now();
        while joined.load(Ordering::Acquire) == 0 && t0.elapsed() < Duration::from_secs(1) {
            std::hint::spin_loop();
        }
    }

    #[test]
    fn members_run_at_most_once_and_the_crew_sleeps_and_wakes() {
        let mut crew = Crew::new(3).unwrap();
        let mut workers_joined = 0;
        for round in 0..50 {
            let seen: Vec<AtomicU32> = (0..3).map(|_| AtomicU32::new(0)).collect();
            crew.run(0, &|m| {
                seen[m.index()].fetch_add(1, Ordering::AcqRel);
                if m.index() == 0 {
                    await_member_1(&seen[1]);
                }
            });
            assert_eq!(seen[0].load(Ordering::Relaxed), 1);
            assert!(seen.iter().all(|s| s.load(Ordering::Relaxed) <= 1));
            workers_joined += seen[1].load(Ordering::Relaxed);
            if round % 10 == 0 {
                // Long enough for the workers to park: they must wake.
                std::thread::sleep(SPIN_TIME * 4);
            }
        }
        assert!(workers_joined > 0, "worker 1 never took part");
    }

    #[test]
    fn a_missing_worker_is_not_waited_for() {
        // Two workers; the job of member 0 takes every chunk before anyone
        // else can: the result is complete whoever joined.
        let mut crew = Crew::new(3).unwrap();
        for _ in 0..200 {
            let hits: Vec<AtomicU32> = (0..8).map(|_| AtomicU32::new(0)).collect();
            crew.run(8, &|m| {
                while let Some(c) = m.claim() {
                    hits[c].fetch_add(1, Ordering::Relaxed);
                }
            });
            assert!(hits.iter().all(|h| h.load(Ordering::Relaxed) == 1));
        }
    }

    #[test]
    fn disjoint_chunks_written_in_parallel() {
        let mut crew = Crew::new(2).unwrap();
        let n = 10_007;
        let chunk = 64;
        let mut v = vec![0_u64; n];
        for step in 1..=30_u64 {
            let d = Disjoint::new(&mut v);
            crew.run(n.div_ceil(chunk), &|m| {
                while let Some(c) = m.claim() {
                    let r = c * chunk..((c + 1) * chunk).min(n);
                    let start = r.start;
                    // SAFETY: a claimed chunk, once.
                    for (i, x) in unsafe { d.get(r) }.iter_mut().enumerate() {
                        *x += (start + i) as u64 * step;
                    }
                }
            });
        }
        let total: u64 = (1..=30).sum();
        assert!(v.iter().enumerate().all(|(i, &x)| x == i as u64 * total));
    }

    #[test]
    fn a_panic_in_a_member_reaches_the_caller_after_all_finish() {
        let mut crew = Crew::new(2).unwrap();
        let done = AtomicU32::new(0);
        let joined = AtomicU32::new(0);
        let r = catch_unwind(AssertUnwindSafe(|| {
            crew.run(0, &|m| {
                if m.index() == 1 {
                    joined.store(1, Ordering::Release);
                    panic!("member 1");
                }
                await_member_1(&joined);
                done.fetch_add(1, Ordering::Relaxed);
            })
        }));
        assert_eq!(
            joined.load(Ordering::Relaxed),
            1,
            "worker 1 did not join within 1 s"
        );
        assert!(r.is_err());
        assert_eq!(done.load(Ordering::Relaxed), 1);
        // The crew still works.
        let seen = AtomicU32::new(0);
        crew.run(0, &|_| {
            seen.fetch_add(1, Ordering::Relaxed);
        });
        assert!((1..=2).contains(&seen.load(Ordering::Relaxed)));
    }
}
