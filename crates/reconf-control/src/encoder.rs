//! Quadrature counting: a software decoder for A/B pin states and a widener for hardware
//! timer counters that wrap at 16 bits.

/// Decodes A/B samples into a signed count (x4 resolution). Transitions that skip a state
/// (both pins changed at once: a missed sample or noise) are counted as errors, not steps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct QuadratureDecoder {
    state: u8,
    count: i32,
    errors: u32,
}

// Index: previous state (2 bits) << 2 | new state; value: step (+1, -1, 0) or 2 for invalid.
// Gray sequence forward: 00 -> 01 -> 11 -> 10 -> 00.
const TABLE: [i8; 16] = [0, 1, -1, 2, -1, 0, 2, 1, 1, 2, 0, -1, 2, -1, 1, 0];

impl QuadratureDecoder {
    /// Starts at count 0 with the pins in the given state.
    pub fn new(a: bool, b: bool) -> Self {
        Self { state: state_of(a, b), count: 0, errors: 0 }
    }

    /// Feeds one sample of the two pins.
    pub fn sample(&mut self, a: bool, b: bool) {
        let new = state_of(a, b);
        let step = TABLE[usize::from(self.state << 2 | new)];
        if step == 2 {
            self.errors = self.errors.wrapping_add(1);
        } else {
            self.count = self.count.wrapping_add(i32::from(step));
        }
        self.state = new;
    }

    /// The count so far.
    pub fn count(&self) -> i32 {
        self.count
    }

    /// Invalid transitions seen.
    pub fn errors(&self) -> u32 {
        self.errors
    }
}

fn state_of(a: bool, b: bool) -> u8 {
    // The bit pattern a<<1 | b; counts 0, 1, 2, 3 are patterns 0b00, 0b01, 0b11, 0b10.
    (u8::from(a) << 1) | u8::from(b)
}

/// Pin states for a given count (the inverse of the decoder), used by the simulator.
pub fn pins_for_count(count: i32) -> (bool, bool) {
    match count.rem_euclid(4) {
        0 => (false, false),
        1 => (false, true),
        2 => (true, true),
        _ => (true, false),
    }
}

/// Widens a 16-bit hardware counter (a timer in encoder mode) to an `i32`, assuming fewer
/// than 32768 counts between two reads.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CountExtender {
    last_raw: u16,
    count: i32,
}

impl CountExtender {
    /// Starts at count 0 with the counter at `raw`.
    pub fn new(raw: u16) -> Self {
        Self { last_raw: raw, count: 0 }
    }

    /// Feeds a new raw reading; returns the widened count.
    pub fn update(&mut self, raw: u16) -> i32 {
        let delta = raw.wrapping_sub(self.last_raw) as i16;
        self.last_raw = raw;
        self.count = self.count.wrapping_add(i32::from(delta));
        self.count
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decoder_follows_the_gray_sequence_both_ways() {
        let mut d = QuadratureDecoder::new(false, false);
        for c in 1..=10 {
            let (a, b) = pins_for_count(c);
            d.sample(a, b);
        }
        assert_eq!(d.count(), 10);
        for c in (-5..10).rev() {
            let (a, b) = pins_for_count(c);
            d.sample(a, b);
        }
        assert_eq!(d.count(), -5);
        assert_eq!(d.errors(), 0);
    }

    #[test]
    fn skipped_state_is_an_error_not_a_step() {
        let mut d = QuadratureDecoder::new(false, false);
        d.sample(true, true);
        assert_eq!(d.count(), 0);
        assert_eq!(d.errors(), 1);
    }

    #[test]
    fn extender_survives_wraps() {
        let mut e = CountExtender::new(65_530);
        assert_eq!(e.update(4), 10);
        assert_eq!(e.update(65_534), 4);
        assert_eq!(e.update(30_000), 30_006);
    }
}
