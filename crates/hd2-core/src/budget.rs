//! A workflow plan's size, known before it runs: the memory it holds and the bytes it writes,
//! for the frontends' budget checks (`hd2_io::memory::check_estimate`).

/// `count` items (`what`) of `each` bytes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Need {
    /// What the items are, for messages ("the sweep's poses").
    pub what: &'static str,
    /// Items.
    pub count: u128,
    /// Bytes an item (on average, everything included).
    pub each: u128,
}

impl Need {
    /// Bytes in all (saturating).
    #[must_use]
    pub fn total(&self) -> u128 {
        self.count.saturating_mul(self.each)
    }
}

/// A plan's size: the memory its run holds and the files it writes (a `Need` of no bytes when
/// it writes none).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Estimate {
    /// Memory held.
    pub memory: Need,
    /// Bytes written to files.
    pub files: Need,
}

impl Estimate {
    /// The estimate of `n` such runs side by side (`hd2 track --compare`'s two).
    #[must_use]
    pub fn times(mut self, n: u128) -> Self {
        self.memory.count = self.memory.count.saturating_mul(n);
        self.files.count = self.files.count.saturating_mul(n);
        self
    }
}
