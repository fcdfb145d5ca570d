//! numpy's legacy global generator: MT19937 with `np.random.seed(int)` seeding and numpy's
//! 53-bit double conversion (docs/families.md §1.7).
//!
//! The rand-params task tables of the reference are drawn with `np.random.seed(1234)` followed by
//! `np.random.uniform(-3, 3, size)` calls; this module reproduces those numbers bit for bit so the
//! 40 tasks equal the reference's. It is used for nothing else: every other random choice in omrl
//! draws from [`crate::seeding`] streams.

const N: usize = 624;
const M: usize = 397;
const MATRIX_A: u32 = 0x9908_b0df;
const UPPER_MASK: u32 = 0x8000_0000;
const LOWER_MASK: u32 = 0x7fff_ffff;

/// The Mersenne Twister MT19937 in the state numpy's `RandomState` keeps.
#[derive(Clone)]
pub struct Mt19937 {
    key: [u32; N],
    pos: usize,
}

impl std::fmt::Debug for Mt19937 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Mt19937").field("pos", &self.pos).finish_non_exhaustive()
    }
}

impl Mt19937 {
    /// The state after `np.random.seed(seed)` with an integer seed (numpy's `mt19937_seed`, the
    /// reference `init_genrand`).
    pub fn new(seed: u32) -> Self {
        let mut key = [0u32; N];
        key[0] = seed;
        for i in 1..N {
            let prev = key[i - 1];
            key[i] = 1_812_433_253u32.wrapping_mul(prev ^ (prev >> 30)).wrapping_add(i as u32);
        }
        Self { key, pos: N }
    }

    /// The 624 words of the key (what `np.random.get_state()[1]` shows).
    pub fn key(&self) -> &[u32; N] {
        &self.key
    }

    fn generate(&mut self) {
        for i in 0..N {
            let y = (self.key[i] & UPPER_MASK) | (self.key[(i + 1) % N] & LOWER_MASK);
            let mag = if y & 1 == 1 { MATRIX_A } else { 0 };
            self.key[i] = self.key[(i + M) % N] ^ (y >> 1) ^ mag;
        }
        self.pos = 0;
    }

    /// The next tempered 32-bit output.
    pub fn next_u32(&mut self) -> u32 {
        if self.pos == N {
            self.generate();
        }
        let mut y = self.key[self.pos];
        self.pos += 1;
        y ^= y >> 11;
        y ^= (y << 7) & 0x9d2c_5680;
        y ^= (y << 15) & 0xefc6_0000;
        y ^ (y >> 18)
    }

    /// numpy's `random_sample()`: `((a >> 5)·2²⁶ + (b >> 6)) / 2⁵³` from two consecutive outputs.
    pub fn random_sample(&mut self) -> f64 {
        let a = f64::from(self.next_u32() >> 5);
        let b = f64::from(self.next_u32() >> 6);
        (a * 67_108_864.0 + b) / 9_007_199_254_740_992.0
    }

    /// numpy's legacy `uniform(low, high)`: `low + (high − low)·random_sample()`.
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        low + (high - low) * self.random_sample()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Expected values from real numpy 2.4.6:
    //   python3 -c 'import numpy as np; np.random.seed(1234); s=np.random.get_state()[1];
    //     print(list(s[:4]), s[623]); print(np.random.random_sample(6).tolist())'
    #[test]
    fn seeding_matches_numpy() {
        let g = Mt19937::new(1234);
        assert_eq!(&g.key()[..4], &[1234, 3_159_640_283, 4_062_961_311, 3_954_462_607]);
        assert_eq!(g.key()[623], 3_064_478_787);
    }

    #[test]
    fn random_sample_matches_numpy_bit_for_bit() {
        let expected = [
            0.1915194503788923,
            0.6221087710398319,
            0.4377277390071145,
            0.7853585837137692,
            0.7799758081188035,
            0.2725926052826416,
        ];
        let mut g = Mt19937::new(1234);
        for e in expected {
            assert_eq!(g.random_sample().to_bits(), f64::to_bits(e));
        }
    }

    #[test]
    fn uniform_is_an_affine_map_of_random_sample() {
        let mut a = Mt19937::new(7);
        let mut b = Mt19937::new(7);
        for _ in 0..1000 {
            let u = a.uniform(-3.0, 3.0);
            assert_eq!(u, -3.0 + 6.0 * b.random_sample());
            assert!((-3.0..3.0).contains(&u));
        }
    }
}
