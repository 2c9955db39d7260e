//! Where every run's randomness comes from (DESIGN 7).
//!
//! An experiment run's seed is a pure function of (scenario, mode, run, N):
//! FNV-1a (64-bit) over the bytes of `"{scenario}/{mode}/{run}/{n}"`, e.g.
//! `"S1/sync/17/3"`. The world then seeds its ChaCha8 streams from it. FNV-1a
//! is fixed by its definition, so the same table comes out on any machine,
//! any Rust version, forever; `launch sim --seed` takes a seed directly.

/// The seed of run `run` (1-based) of `scenario` in `mode` with `n` UAVs.
pub fn run_seed(scenario: &str, mode: &str, run: u32, n: u8) -> u64 {
    fnv1a64(format!("{scenario}/{mode}/{run}/{n}").as_bytes())
}

/// FNV-1a, 64-bit: offset basis 0xcbf29ce484222325, prime 0x100000001b3.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_matches_its_published_test_vectors() {
        // From the FNV reference test suite.
        assert_eq!(fnv1a64(b""), 0xcbf29ce484222325);
        assert_eq!(fnv1a64(b"a"), 0xaf63dc4c8601ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x85944171f73967e8);
    }

    #[test]
    fn seeds_differ_by_every_coordinate() {
        let s = run_seed("S1", "sync", 1, 3);
        assert_ne!(s, run_seed("S2", "sync", 1, 3));
        assert_ne!(s, run_seed("S1", "nonsync", 1, 3));
        assert_ne!(s, run_seed("S1", "sync", 2, 3));
        assert_ne!(s, run_seed("S1", "sync", 1, 4));
        assert_eq!(s, run_seed("S1", "sync", 1, 3));
    }
}
