//! Bit-packed move choices: 2 bits per state (forward, right, left, none).

use messages::Action;
use serde::{Deserialize, Serialize};

/// One move choice per entry, 4 entries per byte.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Packed {
    len: u32,
    bits: Vec<u8>,
}

const NONE: u8 = 3;

fn code(a: Option<Action>) -> u8 {
    match a {
        Some(Action::Forward) => 0,
        Some(Action::Right) => 1,
        Some(Action::Left) => 2,
        // A table never holds a Stop: the Stop rule is applied before it.
        Some(Action::Stop) | None => NONE,
    }
}

impl Packed {
    /// `len` entries, all "none".
    pub fn new(len: usize) -> Packed {
        Packed {
            len: len as u32,
            bits: vec![0xff; len.div_ceil(4)],
        }
    }

    pub fn from_actions(actions: &[Option<Action>]) -> Packed {
        let mut p = Packed::new(actions.len());
        for (i, &a) in actions.iter().enumerate() {
            p.set(i, a);
        }
        p
    }

    pub fn len(&self) -> usize {
        self.len as usize
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The lengths agree: what a loaded table must satisfy before use.
    pub fn is_well_formed(&self) -> bool {
        self.bits.len() == self.len().div_ceil(4)
    }

    /// The move of entry `i`; `None` past the end or where there is none.
    pub fn get(&self, i: usize) -> Option<Action> {
        if i >= self.len() {
            return None;
        }
        match (self.bits.get(i / 4)? >> ((i % 4) * 2)) & 3 {
            0 => Some(Action::Forward),
            1 => Some(Action::Right),
            2 => Some(Action::Left),
            _ => None,
        }
    }

    /// Sets entry `i` (ignored past the end).
    pub fn set(&mut self, i: usize, a: Option<Action>) {
        if i >= self.len() {
            return;
        }
        let shift = (i % 4) * 2;
        if let Some(b) = self.bits.get_mut(i / 4) {
            *b = (*b & !(3 << shift)) | (code(a) << shift);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_round_trip() {
        let acts = [
            Some(Action::Left),
            None,
            Some(Action::Forward),
            Some(Action::Right),
            Some(Action::Left),
        ];
        let p = Packed::from_actions(&acts);
        // Four entries a byte.
        assert_eq!(p.bits.len(), 2);
        for (i, a) in acts.iter().enumerate() {
            assert_eq!(p.get(i), *a);
        }
        assert_eq!(p.get(5), None);
    }
}
