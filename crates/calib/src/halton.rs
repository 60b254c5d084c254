//! Space-filling start designs (Halton) and a small seeded generator, so that every run
//! repeats bit for bit.

/// The `k`-th prime (0: 2), by trial division: a design has one coordinate per parameter,
/// at most a few dozen, so this is cheap next to one forward run.
fn prime(k: usize) -> usize {
    let mut found = 0;
    let mut n = 2;
    loop {
        if (2..n).take_while(|d| d * d <= n).all(|d| n % d != 0) {
            if found == k {
                return n;
            }
            found += 1;
        }
        n += 1;
    }
}

/// The `i`-th Halton point's coordinate `k` in [0, 1): the radical inverse of `i` in the
/// `k`-th prime base, a base of its own for every coordinate.
pub fn point(i: usize, k: usize) -> f64 {
    let base = prime(k);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_primes() {
        let p: Vec<usize> = (0..10).map(prime).collect();
        assert_eq!(p, [2, 3, 5, 7, 11, 13, 17, 19, 23, 29]);
    }

    /// Eight primes indexed `k % 8` made the ninth coordinate of a design repeat the first,
    /// and fits can have 14 parameters (per-phase values).
    #[test]
    fn regression_the_ninth_coordinate_of_a_design_repeated_the_first() {
        let coordinates: Vec<Vec<f64>> = (0..14)
            .map(|k| (1..=16).map(|i| point(i, k)).collect())
            .collect();
        for a in 0..14 {
            for b in a + 1..14 {
                assert_ne!(coordinates[a], coordinates[b], "coordinates {a} and {b}");
            }
        }
        // Each coordinate is the radical inverse in its own base: 1/p for the first point.
        for (k, c) in coordinates.iter().enumerate() {
            assert_eq!(c[0], 1.0 / prime(k) as f64);
        }
    }
}
