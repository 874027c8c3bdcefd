//! Software prefetch for the stepping loop's scattered reads.
//!
//! In a large team the samples an agent's controller reads (its
//! in-neighbours', at random places of the snapshot), its controller's own
//! state (a heap block of its own) and the metric pairs' per-agent terms
//! are far apart in memory; beyond the caches each is a wait for memory of
//! the order of 100 ns, which the hardware prefetchers do not foresee. The
//! loops ask for them a few agents ahead with [`prefetch`], so that the
//! lines are on their way while the agents before are computed.
//!
//! A prefetch is a hint: it reads nothing the program sees, changes no
//! value and cannot fault, so results do not depend on it (the tests run
//! with it on every path). On targets other than x86-64 it does nothing.

/// Bytes of a cache line (x86-64).
const LINE: usize = 64;

/// Asks for the cache lines that hold `*x` (all of them, up to
/// [`MAX_LINES`]) to be brought into every cache level.
#[inline(always)]
pub(crate) fn prefetch<T: ?Sized>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        let p = std::ptr::from_ref(x).cast::<i8>();
        let bytes = std::mem::size_of_val(x).max(1);
        // The lines from the one holding the first byte to the one holding
        // the last.
        let first = p.addr() & !(LINE - 1);
        let lines = ((p.addr() + bytes - 1 - first) / LINE + 1).min(MAX_LINES);
        for k in 0..lines {
            let line = p.wrapping_add(first + k * LINE - p.addr());
            // SAFETY: `prefetch` is a hint to the cache: it does not
            // dereference the address for the program (no fault, no read
            // the program observes, no write), so any address is sound;
            // SSE, which provides it, is part of the x86-64 baseline.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(line) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

/// Asks for the cache lines that hold `*x` (up to [`MAX_LINES`]) with the
/// intent to write them (`prefetchw`): a line another core has read is
/// taken over ahead of the store instead of at it. Where the processor
/// lacks the instruction (CPUID 8000_0001h ECX bit 8; every x86-64 AMD
/// processor and Intel's since Broadwell have it), an ordinary [`prefetch`].
#[inline(always)]
pub(crate) fn prefetch_write<T: ?Sized>(x: &mut T) {
    #[cfg(target_arch = "x86_64")]
    {
        if !*HAS_PREFETCHW {
            return prefetch(x);
        }
        let p = std::ptr::from_mut(x).cast::<u8>().cast_const();
        let bytes = std::mem::size_of_val(x).max(1);
        let first = p.addr() & !(LINE - 1);
        let lines = ((p.addr() + bytes - 1 - first) / LINE + 1).min(MAX_LINES);
        for k in 0..lines {
            let line = p.wrapping_add(first + k * LINE - p.addr());
            // SAFETY: as for `prefetch`: a hint that neither faults nor
            // reads or writes anything the program observes; the processor
            // has the instruction (`HAS_PREFETCHW`).
            unsafe {
                std::arch::asm!(
                    "prefetchw [{0}]",
                    in(reg) line,
                    options(nostack, readonly, preserves_flags)
                );
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

/// Whether the processor has `prefetchw` (CPUID 8000_0001h, ECX bit 8,
/// "3DNowPrefetch"/PRFCHW).
#[cfg(target_arch = "x86_64")]
static HAS_PREFETCHW: std::sync::LazyLock<bool> = std::sync::LazyLock::new(|| {
    use std::arch::x86_64::__cpuid;
    let max_ext = __cpuid(0x8000_0000).eax;
    max_ext >= 0x8000_0001 && __cpuid(0x8000_0001).ecx & (1 << 8) != 0
});

/// Most lines one [`prefetch`] asks for (a controller's state, about 1.2 kB,
/// is 20 lines).
pub(crate) const MAX_LINES: usize = 32;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefetch_changes_nothing_and_accepts_any_size() {
        let v = vec![1.5_f64; 1000];
        prefetch(&v[..]);
        prefetch(&v[3]);
        prefetch(&());
        let big = [0_u8; 10_000];
        prefetch(&big);
        assert!(v.iter().all(|&x| x == 1.5));
        assert!(big.iter().all(|&x| x == 0));
    }
}
