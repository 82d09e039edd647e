//! FNV-1a over bytes (64 bits): the change detector behind the table's digest, the
//! layout fingerprints and the shared grid's check of its positions. It tells two
//! states apart; it is no defence against a collision made on purpose.

/// A running FNV-1a hash.
#[derive(Clone, Copy, Debug)]
pub struct Fnv1a(u64);

impl Default for Fnv1a {
    fn default() -> Self {
        Fnv1a(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv1a {
    pub fn bytes(mut self, bytes: &[u8]) -> Self {
        for &b in bytes {
            self.0 = (self.0 ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
        }
        self
    }

    /// A word, as its little-endian bytes.
    pub fn word(self, x: u64) -> Self {
        self.bytes(&x.to_le_bytes())
    }

    pub fn finish(self) -> u64 {
        self.0
    }
}
