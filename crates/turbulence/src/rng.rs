//! Deterministic random streams: every stream is derived from (seed, purpose, index) with
//! ChaCha20, so realizations do not depend on call order or thread count. No global RNG.

use rand::SeedableRng;
use rand_chacha::ChaCha20Rng;

/// What a random stream is used for (part of its identity).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Purpose {
    /// White inputs of the per-channel Markov processes of a turbulence realization.
    Turbulence,
    /// Initial (stationary) states of those processes.
    TurbulenceInitialState,
    /// Receiver background and reverberation white noise.
    WhiteNoise,
    /// Synthetic recordings (tests, examples).
    SyntheticRecording,
    /// A purpose defined by the user of the crate.
    Other(u32),
}

impl Purpose {
    fn code(self) -> u32 {
        match self {
            Purpose::Turbulence => 1,
            Purpose::TurbulenceInitialState => 2,
            Purpose::WhiteNoise => 3,
            Purpose::SyntheticRecording => 4,
            Purpose::Other(c) => 0x8000_0000 | c,
        }
    }
}

/// The ChaCha20 stream for (seed, purpose, index): key = seed and purpose, stream = index.
pub fn stream(seed: u64, purpose: Purpose, index: u64) -> ChaCha20Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..12].copy_from_slice(&purpose.code().to_le_bytes());
    let mut rng = ChaCha20Rng::from_seed(key);
    rng.set_stream(index);
    rng
}
