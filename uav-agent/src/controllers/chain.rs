//! One goal's receding-horizon chain as the runtime holds it and the
//! artifact stores it.

use crate::rh::{ChainResult, Form, Range};
use crate::synth::RhFamily;
use crate::table::Packed;
use messages::{Action, Cell, Map};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;

/// One goal's receding-horizon chain as the runtime holds it.
///
/// Region `j`'s table covers the poses of bands `ranges[j - 1]` (its
/// game's domain), listed band by band and in pose order inside a band, so
/// a lookup is a few index reads whatever the map.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChainTable {
    pub goal: Cell,
    /// Game kept per region (`regions[j - 1]`), strict or reach.
    pub forms: Vec<Form>,
    /// Band of each pose of Phi after Algorithm 2.
    pub bands: Vec<u8>,
    /// Bands each region's game ranged over.
    pub ranges: Vec<Range>,
    /// Region `j` at index `j - 1`: the move per pose of its range where it wins.
    pub regions: Vec<Packed>,
    pub realizable: Vec<bool>,
    /// Derived from `bands`: `start[b]` poses lie in bands below `b`.
    start: Vec<u32>,
    /// Derived from `bands`: a pose's place among the poses of its band.
    slot: Vec<u16>,
}

/// What an artifact stores of a chain (the derived index is rebuilt):
/// borrowed when written, owned when read.
#[derive(Serialize, Deserialize)]
struct ChainWire<'a> {
    goal: Cell,
    forms: Cow<'a, [Form]>,
    bands: Cow<'a, [u8]>,
    ranges: Cow<'a, [Range]>,
    regions: Cow<'a, [Packed]>,
    realizable: Cow<'a, [bool]>,
}

impl Serialize for ChainTable {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        ChainWire {
            goal: self.goal,
            forms: Cow::Borrowed(&self.forms),
            bands: Cow::Borrowed(&self.bands),
            ranges: Cow::Borrowed(&self.ranges),
            regions: Cow::Borrowed(&self.regions),
            realizable: Cow::Borrowed(&self.realizable),
        }
        .serialize(s)
    }
}

impl<'de> Deserialize<'de> for ChainTable {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        ChainWire::deserialize(d).map(ChainTable::with_index)
    }
}

impl ChainTable {
    fn with_index(w: ChainWire<'_>) -> ChainTable {
        let bands = w.bands.into_owned();
        let top = bands.iter().copied().max().map_or(0, usize::from);
        let mut count = vec![0u32; top + 2];
        let mut slot = Vec::with_capacity(bands.len());
        for &b in &bands {
            slot.push(count[usize::from(b) + 1] as u16);
            count[usize::from(b) + 1] += 1;
        }
        for b in 1..count.len() {
            count[b] += count[b - 1];
        }
        ChainTable {
            goal: w.goal,
            forms: w.forms.into_owned(),
            bands,
            ranges: w.ranges.into_owned(),
            regions: w.regions.into_owned(),
            realizable: w.realizable.into_owned(),
            start: count,
            slot,
        }
    }

    pub fn from_chain(c: &ChainResult) -> ChainTable {
        let mut t = ChainTable::with_index(ChainWire {
            goal: c.goal,
            forms: c.regions.iter().map(|r| r.form).collect(),
            bands: Cow::Borrowed(&c.bands),
            ranges: c.regions.iter().map(|r| r.range).collect(),
            regions: Cow::Owned(Vec::new()),
            realizable: c.regions.iter().map(|r| r.realizable).collect(),
        });
        t.regions = c
            .regions
            .iter()
            .map(|r| Packed::new(t.range_len(r.range).unwrap_or(0)))
            .collect();
        for r in &c.regions {
            for &(p, a) in &r.actions {
                t.set(r.j, usize::from(p), Some(a));
            }
        }
        t
    }

    /// Poses in bands `lo..=hi`; `None` past the last band.
    fn range_len(&self, (lo, hi): Range) -> Option<usize> {
        let end = *self.start.get(usize::from(hi) + 1)?;
        let begin = *self.start.get(usize::from(lo))?;
        (lo <= hi).then(|| (end - begin) as usize)
    }

    /// Where `pose` sits in region `j`'s table, if in its range.
    fn entry(&self, j: u8, pose: usize) -> Option<usize> {
        let (lo, hi) = *self.ranges.get(usize::from(j).checked_sub(1)?)?;
        let b = *self.bands.get(pose)?;
        if b < lo || b > hi {
            return None;
        }
        Some(
            (self.start[usize::from(b)] - self.start[usize::from(lo)]) as usize
                + usize::from(self.slot[pose]),
        )
    }

    /// The move of region `j` at `pose`, if it wins there.
    pub fn action(&self, j: u8, pose: usize) -> Option<Action> {
        let i = self.entry(j, pose)?;
        self.regions.get(usize::from(j) - 1)?.get(i)
    }

    /// Sets region `j`'s move at `pose` (ignored outside its range).
    pub fn set(&mut self, j: u8, pose: usize, a: Option<Action>) {
        if let Some(i) = self.entry(j, pose) {
            if let Some(t) = self.regions.get_mut(usize::from(j) - 1) {
                t.set(i, a);
            }
        }
    }

    /// The sizes agree with each other and with Phi: what a loaded chain
    /// must satisfy before use.
    pub fn is_well_formed(&self, phi: usize) -> bool {
        self.bands.len() == phi
            && self.regions.len() == self.realizable.len()
            && self.regions.len() == self.forms.len()
            && self.regions.len() == self.ranges.len()
            && self.regions.len() <= usize::from(u8::MAX - 1)
            && self
                .regions
                .iter()
                .zip(&self.ranges)
                .all(|(t, &r)| t.is_well_formed() && self.range_len(r) == Some(t.len()))
    }
}

/// The runtime's chains, one per goal, from a family (the mixed one).
pub fn chain_tables(map: &Map, family: &RhFamily) -> Vec<Option<ChainTable>> {
    let mut out = vec![None; map.cell_count()];
    for c in &family.chains {
        out[map.index(c.goal)] = Some(ChainTable::from_chain(c));
    }
    out
}
