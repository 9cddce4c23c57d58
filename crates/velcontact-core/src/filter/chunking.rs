//! What makes the filter's results the same bits on any number of threads:
//! fixed chunks of particles, whose partial results are combined in chunk
//! order, and one random stream per particle, keyed by `(seed, step,
//! place)`.

use crate::rng::SplitMix64;

/// Particles per chunk of every parallel pass. The chunks are fixed, and
/// their partial results are combined in chunk order, so the bits do not
/// depend on the thread count. The passes of a step hand each chunk to
/// rayon as a task of its own (`with_max_len(1)`), not the few runs of
/// chunks its splitting would make: when a thread is held up on a shared
/// machine, the others take the chunks it has not started, and the step's
/// slow tail shrinks (`docs/bench-log/2026-12.md`).
pub(super) const CHUNK: usize = 512;

/// The random stream of particle place `i` at step `step`; `u64::MAX` and
/// `u64::MAX - 1` as `i` or `step` key the draws that are not a particle's
/// (a reset's placement, the resampling offset).
pub(super) fn stream(seed: u64, step: u64, i: u64) -> SplitMix64 {
    let mut s = SplitMix64::new(
        seed ^ step.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ i.wrapping_mul(0xD1B5_4A32_D192_ED03),
    );
    s.next_u64();
    s
}
