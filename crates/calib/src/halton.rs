//! Space-filling start designs (Halton) and a small seeded generator, so that every run
//! repeats bit for bit.

const PRIMES: [usize; 8] = [2, 3, 5, 7, 11, 13, 17, 19];

/// The `i`-th Halton point's coordinate `k` in [0, 1).
pub fn point(i: usize, k: usize) -> f64 {
    let base = PRIMES[k % PRIMES.len()];
    let (mut f, mut r, mut n) = (1.0, 0.0, i);
    while n > 0 {
        f /= base as f64;
        r += f * (n % base) as f64;
        n /= base;
    }
    r
}

/// A Cranley–Patterson shift of `dims` coordinates from a seed (all zero for seed 0).
pub fn rotation(seed: u64, dims: usize) -> Vec<f64> {
    if seed == 0 {
        return vec![0.0; dims];
    }
    let mut rng = Rng::new(seed);
    (0..dims).map(|_| rng.uniform()).collect()
}

/// The seeded generator lives with the microstructure generator that needs it too.
pub use fracfit_specimen::rng::Rng;
