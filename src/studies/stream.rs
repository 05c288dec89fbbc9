//! The memory bandwidth of this machine, measured the way McCalpin's STREAM
//! benchmark does (McCalpin 1995, "Memory bandwidth and machine balance in
//! current high performance computers", IEEE TCCA Newsletter): the triad
//! `a = b + s c` over three arrays far larger than the caches, on the rayon
//! pool, best of several repetitions, counting 24 B per element (two reads
//! and one write; the write-allocate read is not counted, as in STREAM).
//! `bench melt` divides each phase's estimated traffic by it to say how far
//! the phase is from the bandwidth bound.

use rayon::prelude::*;
use std::time::Instant;

/// Elements per array: 2^23 f64 = 64 MiB each, 192 MiB in all (STREAM asks
/// for at least four times the last-level cache).
pub const STREAM_ELEMENTS: usize = 1 << 23;

/// Timed repetitions (the best is reported).
pub const STREAM_REPETITIONS: usize = 5;

/// Triad bandwidth in bytes per second over arrays of `elements` values,
/// best of `repetitions`.
pub fn triad_bandwidth(elements: usize, repetitions: usize) -> f64 {
    let b = vec![1.0f64; elements];
    let c = vec![2.0f64; elements];
    let mut a = vec![0.0f64; elements];
    let s = 3.0;
    // The first pass faults the pages in and is not timed.
    triad(&mut a, &b, &c, s);
    let mut best = f64::INFINITY;
    for _ in 0..repetitions.max(1) {
        let start = Instant::now();
        triad(&mut a, &b, &c, s);
        best = best.min(start.elapsed().as_secs_f64());
    }
    // Keep the result alive so the passes are not optimised away.
    std::hint::black_box(&a);
    24.0 * elements as f64 / best
}

fn triad(a: &mut [f64], b: &[f64], c: &[f64], s: f64) {
    a.par_chunks_mut(1 << 14).zip(b.par_chunks(1 << 14)).zip(c.par_chunks(1 << 14)).for_each(|((a, b), c)| {
        for ((a, &b), &c) in a.iter_mut().zip(b).zip(c) {
            *a = b + s * c;
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_triad_computes_b_plus_s_c_and_reports_a_finite_rate() {
        let (b, c) = (vec![1.5; 1000], vec![-2.0; 1000]);
        let mut a = vec![0.0; 1000];
        triad(&mut a, &b, &c, 3.0);
        assert!(a.iter().all(|&v| v == 1.5 - 6.0));
        let rate = triad_bandwidth(1 << 12, 2);
        assert!(rate.is_finite() && rate > 0.0);
    }
}
