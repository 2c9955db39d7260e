//! A trace's frames: its lines but the header (which names the radio, if
//! any) and an emulated radio's closing line of counts. Two runs that
//! differ only in how their radio is described have the same frames.
//! (launch's own tests include this file by its path.)

/// How a radio's line of counts begins.
const RADIO_LINE: &str = "{\"radio\"";

/// The frames of `trace`.
pub fn frames(trace: &str) -> Vec<&str> {
    trace
        .lines()
        .skip(1)
        .filter(|l| !l.starts_with(RADIO_LINE))
        .collect()
}

/// Does `trace` end with an emulated radio's line of counts?
pub fn ends_with_radio_counts(trace: &str) -> bool {
    trace
        .lines()
        .last()
        .is_some_and(|l| l.starts_with(RADIO_LINE))
}
