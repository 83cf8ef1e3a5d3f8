//! A workflow plan's size, known before it runs: the memory it holds and the bytes it writes,
//! for the frontends' budget checks (`hd2_io::memory::check_estimate`).

/// A plan's size: `count` items (`what`) of `held_each` bytes held in memory (on average, all
/// included) and `written_each` bytes written to files, for a memory and disk budget
/// (`hd2_io::memory::check_estimate`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Estimate {
    /// What the items are, for messages ("the sweep's poses").
    pub what: &'static str,
    /// Items.
    pub count: u128,
    /// Bytes held an item (memory).
    pub held_each: u128,
    /// Bytes written an item (files; 0 when nothing is written).
    pub written_each: u128,
}

impl Estimate {
    /// Memory held in all (bytes, saturating).
    #[must_use]
    pub fn held(&self) -> u128 {
        self.count.saturating_mul(self.held_each)
    }

    /// Bytes written in all (saturating).
    #[must_use]
    pub fn written(&self) -> u128 {
        self.count.saturating_mul(self.written_each)
    }
}
