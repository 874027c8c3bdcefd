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
//! take from another's only when its own are done. The blocks follow the
//! balance ([`Blocks`]): a member that took chunks from another's block at
//! one job owns more of them at the next job of the same size, so that in
//! a steady state few chunks change member from one step to the next (with
//! blocks fixed at an even split, a 1 000-agent team on two threads moved
//! 7–9 of its 63 chunks between the cores at every step: about 130 agents'
//! state, a cache line at a time).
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
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, AtomicUsize, Ordering};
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

/// A value on a cache line of its own (no false sharing between members;
/// 128 bytes: the adjacent-line prefetcher fetches lines in pairs).
#[repr(align(128))]
#[derive(Debug, Default)]
pub(super) struct Padded<T>(pub(super) T);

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
    blocks: Blocks,
}

/// Job sizes (chunk counts) whose blocks [`Blocks`] remembers: the phases
/// of a step have a few distinct sizes.
const BLOCK_MEMORY: usize = 4;

/// Each member's block of chunks for the next job of a given chunk count:
/// an even split at first; after each job, halfway from the blocks it had
/// to the number of chunks each member claimed in it. Which member runs a
/// chunk never changes a result (the jobs' contract): this only decides
/// whose cache an agent's state stays in.
struct Blocks {
    /// `(chunks, block size per member)`, at most [`BLOCK_MEMORY`], all
    /// allocated when the crew is built.
    entries: Vec<(usize, Vec<u32>)>,
    /// The entry a new chunk count replaces next.
    replace: usize,
}

impl Blocks {
    fn new(threads: usize) -> Self {
        Blocks {
            entries: (0..BLOCK_MEMORY)
                .map(|_| (usize::MAX, vec![0; threads]))
                .collect(),
            replace: 0,
        }
    }

    /// The blocks for a job of `chunks` chunks (an even split if this size
    /// is new, or no longer remembered).
    fn sizes(&mut self, chunks: u32) -> &[u32] {
        let c = chunks as usize;
        let k = match self.entries.iter().position(|e| e.0 == c) {
            Some(k) => k,
            None => {
                let k = self.replace;
                self.replace = (k + 1) % self.entries.len();
                let e = &mut self.entries[k];
                e.0 = c;
                let t = e.1.len() as u64;
                for (m, size) in e.1.iter_mut().enumerate() {
                    let lo = (m as u64 * u64::from(chunks)) / t;
                    let hi = ((m as u64 + 1) * u64::from(chunks)) / t;
                    *size = (hi - lo) as u32;
                }
                k
            }
        };
        &self.entries[k].1
    }

    /// After a job of `chunks` chunks in which member m claimed
    /// `claimed(m)`: the blocks of the next such job.
    fn learn(&mut self, chunks: u32, claimed: impl Fn(usize) -> u32) {
        let Some(e) = self.entries.iter_mut().find(|e| e.0 == chunks as usize) else {
            return;
        };
        // A job that left chunks unclaimed (its contract is to claim them
        // all) says nothing about the balance; and blocks that did not
        // cover every chunk would hand out fewer.
        let total: u64 = (0..e.1.len()).map(|m| u64::from(claimed(m))).sum();
        if total != u64::from(chunks) {
            return;
        }
        // Each block's end halfway between its end and the claims' (both
        // running sums reach `chunks`), rounded toward the claims' so that
        // the blocks reach them.
        let (mut old, mut new, mut end) = (0_u64, 0_u64, 0_u64);
        for (m, size) in e.1.iter_mut().enumerate() {
            old += u64::from(*size);
            new += u64::from(claimed(m));
            let next = (old + new + u64::from(new > old)) / 2;
            *size = (next - end) as u32;
            end = next;
        }
        debug_assert_eq!(end, u64::from(chunks));
    }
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
            blocks: Blocks::new(threads),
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
        let chunks = u32::try_from(chunks).expect("fewer than 2^32 chunks");
        let me = Member {
            index: 0,
            chunks: &sh.chunks,
        };
        if self.workers.is_empty() {
            sh.chunks.reset(&[chunks]);
            job(&me);
            return;
        }
        sh.chunks.reset(self.blocks.sizes(chunks));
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
        // Every member that joined is done (`Wait`): its claims are counted.
        self.blocks.learn(chunks, |m| sh.chunks.claimed(m));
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

/// The chunk cursors of a job: member k owns a block of consecutive
/// chunks (the k-th of the sizes given to [`Chunks::reset`]), takes them
/// from the front and, once they are gone, takes the others' from their
/// backs. Each cursor is one word `front << 32 | back`, changed by
/// compare-and-swap, so a chunk is handed out once.
struct Chunks {
    cursors: Vec<Padded<AtomicU64>>,
    /// Chunks each member claimed in the current job (written by that
    /// member only).
    claimed: Vec<Padded<AtomicU32>>,
}

impl Chunks {
    fn new(threads: usize) -> Self {
        Chunks {
            cursors: (0..threads).map(|_| Padded::default()).collect(),
            claimed: (0..threads).map(|_| Padded::default()).collect(),
        }
    }

    /// Sets the cursors for a job whose member k owns the next `sizes[k]`
    /// chunks (no member is claiming). Members beyond `sizes` own none.
    fn reset(&self, sizes: &[u32]) {
        let mut start = 0_u64;
        for (k, (cur, n)) in self.cursors.iter().zip(&self.claimed).enumerate() {
            let end = start + u64::from(sizes.get(k).copied().unwrap_or(0));
            cur.0.store((start << 32) | end, Ordering::Relaxed);
            n.0.store(0, Ordering::Relaxed);
            start = end;
        }
    }

    /// Chunks member k claimed in the job just finished.
    fn claimed(&self, k: usize) -> u32 {
        self.claimed[k].0.load(Ordering::Relaxed)
    }

    #[inline]
    fn claim(&self, k: usize) -> Option<usize> {
        let c = self.take(k);
        if c.is_some() {
            let n = &self.claimed[k].0;
            n.store(n.load(Ordering::Relaxed) + 1, Ordering::Relaxed);
        }
        c
    }

    /// The next chunk for member k ([`Member::claim`]), not yet counted.
    #[inline]
    fn take(&self, k: usize) -> Option<usize> {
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

    #[test]
    fn blocks_start_even_and_move_halfway_to_the_claims() {
        let mut b = Blocks::new(2);
        assert_eq!(b.sizes(66), [33, 33]);
        b.learn(66, |m| [40, 26][m]);
        assert_eq!(b.sizes(66), [37, 29]);
        b.learn(66, |m| [40, 26][m]);
        assert_eq!(b.sizes(66), [39, 27]);
        // They reach the claims, and stay while the claims do.
        for _ in 0..20 {
            b.learn(66, |m| [40, 26][m]);
        }
        assert_eq!(b.sizes(66), [40, 26]);
        b.learn(66, |m| [0, 66][m]);
        assert_eq!(b.sizes(66), [20, 46]);
        // Claims that do not cover the job leave the blocks as they were.
        b.learn(66, |m| [1, 2][m]);
        assert_eq!(b.sizes(66), [20, 46]);
        // Another job size has blocks of its own.
        assert_eq!(b.sizes(7), [3, 4]);
        assert_eq!(b.sizes(66), [20, 46]);

        let mut b = Blocks::new(3);
        assert_eq!(b.sizes(10), [3, 3, 4]);
        b.learn(10, |m| [10, 0, 0][m]);
        let s = b.sizes(10).to_vec();
        assert_eq!(s, [7, 1, 2]);
        assert_eq!(s.iter().sum::<u32>(), 10);
        // Only BLOCK_MEMORY sizes are remembered: the oldest goes first.
        for c in [11, 12, 13] {
            b.sizes(c);
        }
        b.learn(11, |m| [11, 0, 0][m]);
        assert_eq!(b.sizes(10), [7, 1, 2]);
        assert_eq!(b.sizes(11), [7, 2, 2]);
        b.sizes(14); // replaces 10, the first remembered
        assert_eq!(b.sizes(11), [7, 2, 2]);
        assert_eq!(b.sizes(10), [3, 3, 4]);
    }

    #[test]
    fn a_member_that_does_more_owns_more_and_every_chunk_is_still_claimed_once() {
        // Member 0 takes its chunks quickly and member 1 slowly: the blocks
        // move toward member 0, and no job misses or repeats a chunk.
        let mut crew = Crew::new(2).unwrap();
        let chunks = 40;
        for _ in 0..30 {
            let hits: Vec<AtomicU32> = (0..chunks).map(|_| AtomicU32::new(0)).collect();
            crew.run(chunks, &|m| {
                while let Some(c) = m.claim() {
                    hits[c].fetch_add(1, Ordering::Relaxed);
                    if m.index() == 1 {
                        std::thread::sleep(Duration::from_micros(200));
                    }
                }
            });
            assert!(hits.iter().all(|h| h.load(Ordering::Relaxed) == 1));
        }
        let s = crew.blocks.sizes(chunks as u32);
        assert_eq!(s.iter().sum::<u32>(), chunks as u32);
        assert!(s[0] > s[1], "blocks {s:?}");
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
