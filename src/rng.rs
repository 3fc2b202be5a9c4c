//! The crate's deterministic random generators, in one place, so that every scene repeats
//! exactly on any machine: [`SplitMix`] places the press's granules and draws their radii;
//! [`Lcg`] jitters the box bed's lattice ([`crate::scene::BoxBed`]). Each is kept for the
//! scene that uses it, whose tests' figures depend on its exact sequence.

/// SplitMix64 (Steele, Lea and Flood 2014): a 64-bit state advanced by a constant, its
/// output mixed by two multiply-xorshift steps.
#[derive(Debug, Clone)]
pub(crate) struct SplitMix(u64);

impl SplitMix {
    /// The generator started from `seed`.
    pub(crate) fn new(seed: u64) -> SplitMix {
        SplitMix(seed)
    }

    /// The next value, uniform in [0, 1) (53 bits).
    pub(crate) fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A 64-bit linear congruential generator (Knuth's MMIX multiplier and increment), its
/// output the state's top 31 bits.
#[derive(Debug, Clone)]
pub(crate) struct Lcg(u64);

impl Lcg {
    /// The generator started from `seed` (the state before the first step).
    pub(crate) fn new(seed: u64) -> Lcg {
        Lcg(seed)
    }

    /// The next value, uniform in [0, 1) (31 bits, exact in `f64`).
    pub(crate) fn next_f64(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 33) as f64 / (1u64 << 31) as f64
    }
}
