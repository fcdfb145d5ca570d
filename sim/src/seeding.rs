//! Explicit RNG streams derived from one run seed.
//!
//! Every random choice in omrl draws from a stream named by a path of labels under the run seed
//! (`stream(seed, &["sac", "task", "7", "explore"])`), so adding a new consumer never shifts the
//! numbers another consumer sees, and no global RNG exists. Streams are ChaCha8 (value-stable
//! across `rand_chacha` releases) keyed by a 256-bit SplitMix64 hash of the seed and labels.

use rand::SeedableRng;
pub use rand_chacha::ChaCha8Rng as StreamRng;

fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The 32-byte key of the stream `labels` under `seed`.
pub fn stream_key(seed: u64, labels: &[&str]) -> [u8; 32] {
    let mut state = seed ^ 0x6F6D_726C_5F73_6565; // "omrl_see"
    splitmix64(&mut state);
    for label in labels {
        for &byte in label.as_bytes() {
            state ^= u64::from(byte);
            splitmix64(&mut state);
        }
        // A separator, so ["ab","c"] and ["a","bc"] differ.
        state ^= 0xFF;
        splitmix64(&mut state);
    }
    let mut key = [0u8; 32];
    for chunk in key.chunks_exact_mut(8) {
        chunk.copy_from_slice(&splitmix64(&mut state).to_le_bytes());
    }
    key
}

/// A fresh RNG for the stream `labels` under `seed`.
pub fn stream(seed: u64, labels: &[&str]) -> StreamRng {
    StreamRng::from_seed(stream_key(seed, labels))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: u64 = stream(0, &["x"]).random();
        assert_eq!(a, stream(0, &["x"]).random::<u64>());
        assert_ne!(a, stream(1, &["x"]).random::<u64>());
        assert_ne!(a, stream(0, &["y"]).random::<u64>());
        assert_ne!(stream_key(0, &["ab", "c"]), stream_key(0, &["a", "bc"]));
    }
}
