use super::*;
use crate::model::types::{Cell, Tick, UavId};

const BASE: Cell = Cell::new(0, 4);

/// A lossy, late radio with an outage and a bandwidth cap; read from TOML,
/// the form a run's settings come in.
fn lossy() -> Radio {
    Radio::parse(
        "per_tick = 2\n\
         [range]\nreliable = 3.0\nlost = 7.0\nbase_loss = 0.05\n\
         [latency]\nfixed = 1\njitter = 2\n\
         [[outage]]\nfrom = 200\nto = 260\nuav = 2\nways = \"down\"\n",
        "lossy.toml",
    )
    .expect("valid settings")
}

/// The fates of message `index` sent at each of `ticks`, one letter each:
/// the delay in ticks when it arrives, `R` lost to range, `B` to bandwidth,
/// `O` to an outage.
fn fate_letters(
    r: &Radio,
    seed: u64,
    (link, d, index): (UavId, Direction, u32),
    drone: Cell,
    ticks: std::ops::Range<u32>,
) -> String {
    ticks
        .map(
            |t| match r.deliver(seed, link, d, Tick(t), index, drone, BASE) {
                Fate::Arrives(a) => char::from_digit(a.0 - t, 10).expect("delay under 10"),
                Fate::Range => 'R',
                Fate::Bandwidth => 'B',
                Fate::Outage => 'O',
            },
        )
        .collect()
}

#[test]
fn pinned_draws_of_a_fixed_seed() {
    // Literals computed once from the stream: a change to the hash, the
    // purposes or the order of the rules changes them and fails here.
    let r = lossy();
    // (5,5) is 5.1 cells from the base: loss 0.05 + 0.95 * 0.525.
    let down = fate_letters(
        &r,
        7,
        (UavId(1), Direction::Down, 0),
        Cell::new(5, 5),
        0..60,
    );
    assert_eq!(
        down,
        "R11R1R2RRRR2RR3RR3R1RRR2RRRR12R31RR1331R1R3RR2RR1RRR11R1R2RR"
    );
    let up = fate_letters(&r, 7, (UavId(1), Direction::Up, 0), Cell::new(5, 5), 0..60);
    assert_eq!(
        up,
        "1R2332RRRR1R2R1R1RR33112RR223R2R3RR1R22RR3RR3RR2RRR13RR2311R"
    );
    // Another seed, near the base (only the base loss), the second message
    // of a tick; then the third, always over the cap, and the outage.
    let near = fate_letters(
        &r,
        8,
        (UavId(2), Direction::Down, 1),
        Cell::new(1, 5),
        190..230,
    );
    assert_eq!(near, "2131131323OOOOOOOOOOOOOOOOOOOOOOOOOOOOOO");
    let capped = fate_letters(&r, 8, (UavId(0), Direction::Up, 2), Cell::new(1, 5), 0..5);
    assert_eq!(capped, "BBBBB");
}

#[test]
fn a_perfect_radio_delivers_everything_at_once() {
    let r = Radio::perfect();
    assert_eq!(r.max_delay(), 0);
    for t in 0..100 {
        assert_eq!(
            r.deliver(
                9,
                UavId(1),
                Direction::Up,
                Tick(t),
                0,
                Cell::new(9, 9),
                BASE
            ),
            Fate::Arrives(Tick(t))
        );
    }
}

#[test]
fn decisions_repeat_exactly_for_a_seed_and_differ_for_another() {
    let r = lossy();
    let fates = |seed| -> Vec<Fate> {
        (0..500)
            .map(|t| {
                r.deliver(
                    seed,
                    UavId(1),
                    Direction::Down,
                    Tick(t),
                    0,
                    Cell::new(5, 5),
                    BASE,
                )
            })
            .collect()
    };
    assert_eq!(fates(7), fates(7));
    assert_ne!(fates(7), fates(8));
}

#[test]
fn a_drone_beyond_range_gets_nothing_and_one_within_loses_only_the_base_loss() {
    let r = lossy();
    // (8,8) is sqrt(64 + 16) = 8.9 cells from (0,4): beyond lost = 7.
    let far = (0..1000)
        .filter(|&t| {
            matches!(
                r.deliver(
                    3,
                    UavId(0),
                    Direction::Up,
                    Tick(t),
                    0,
                    Cell::new(8, 8),
                    BASE
                ),
                Fate::Arrives(_)
            )
        })
        .count();
    assert_eq!(far, 0);
    // (1,5) is 1.4 cells away: only the 5 % base loss applies.
    let near = (0..10_000)
        .filter(|&t| {
            r.deliver(
                3,
                UavId(0),
                Direction::Up,
                Tick(t),
                0,
                Cell::new(1, 5),
                BASE,
            ) == Fate::Range
        })
        .count();
    assert!((350..650).contains(&near), "{near} of 10000 lost");
}

#[test]
fn an_outage_blocks_exactly_its_ticks_link_and_direction() {
    let r = Radio {
        outages: vec![Outage {
            from: 200,
            to: 260,
            uav: Some(2),
            ways: Ways::Down,
        }],
        ..Radio::perfect()
    };
    for t in 0..400u32 {
        let f = r.deliver(1, UavId(2), Direction::Down, Tick(t), 0, BASE, BASE);
        assert_eq!(f == Fate::Outage, (200..=260).contains(&t), "tick {t}");
        // Other drones and the uplink are untouched.
        assert_eq!(
            r.deliver(1, UavId(1), Direction::Down, Tick(t), 0, BASE, BASE),
            Fate::Arrives(Tick(t))
        );
        assert_eq!(
            r.deliver(1, UavId(2), Direction::Up, Tick(t), 0, BASE, BASE),
            Fate::Arrives(Tick(t))
        );
    }
}

#[test]
fn the_bandwidth_cap_drops_the_later_messages_of_a_tick() {
    let r = Radio {
        per_tick: Some(1),
        ..Radio::perfect()
    };
    assert_eq!(
        r.deliver(1, UavId(0), Direction::Down, Tick(5), 0, BASE, BASE),
        Fate::Arrives(Tick(5))
    );
    assert_eq!(
        r.deliver(1, UavId(0), Direction::Down, Tick(5), 1, BASE, BASE),
        Fate::Bandwidth
    );
}

#[test]
fn latency_stays_within_fixed_plus_jitter_and_uses_the_whole_range() {
    let r = Radio {
        latency: Latency {
            fixed: 1,
            jitter: 2,
        },
        ..Radio::perfect()
    };
    let mut seen = [false; 3];
    for t in 0..300u32 {
        match r.deliver(4, UavId(3), Direction::Down, Tick(t), 0, BASE, BASE) {
            Fate::Arrives(a) => {
                let late = a.0 - t;
                assert!((1..=3).contains(&late));
                seen[(late - 1) as usize] = true;
            }
            f => panic!("{f:?}"),
        }
    }
    assert_eq!(seen, [true; 3]);
}

#[test]
fn link_stats_count_every_fate() {
    let mut s = LinkStats::default();
    s.record(Tick(1), Fate::Arrives(Tick(1)));
    s.record(Tick(1), Fate::Arrives(Tick(3)));
    s.record(Tick(1), Fate::Outage);
    s.record(Tick(1), Fate::Bandwidth);
    s.record(Tick(1), Fate::Range);
    assert_eq!(
        (
            s.sent,
            s.delivered,
            s.late,
            s.lost,
            s.lost_outage,
            s.lost_bandwidth,
            s.lost_range
        ),
        (5, 2, 1, 3, 1, 1, 1)
    );
}

#[test]
fn settings_survive_toml_and_resolve_their_seed() {
    let r = lossy();
    assert_eq!(Radio::parse(&r.to_toml(), "x").unwrap(), r);
    let fixed = r.resolved(77);
    assert_eq!(fixed.seed, Some(77));
    assert_eq!(Radio::parse(&fixed.to_toml(), "x").unwrap(), fixed);
    // A seed given stays.
    assert_eq!(fixed.resolved(5).seed, Some(77));
    let e = r.clone().link_model(BASE, "r.toml").unwrap_err();
    assert!(e.0.contains("needs the radio's seed"), "{e}");
    let m = fixed.link_model(BASE, "r.toml").unwrap();
    assert_eq!(m.seed, 77);
    // Max delay 1 + 2: a message due at 10 was sent at 7..=10.
    let w: Window<u32, ()> = Window::new(m.radio.max_delay());
    let ticks: Vec<u32> = w.ticks(Tick(10)).map(|t| t.0).collect();
    assert_eq!(ticks, vec![7, 8, 9, 10]);
    assert_eq!(w.ticks(Tick(1)).count(), 2);
}

#[test]
fn a_history_keeps_the_last_ticks_once_each() {
    let mut h = History::new(3);
    for t in 0..5u32 {
        h.record(Tick(t), t * 10);
        h.record(Tick(t), 999); // a re-sent frame changes nothing
    }
    assert_eq!(h.oldest(), Some(Tick(2)));
    assert_eq!(h.at(Tick(4)), Some(&40));
    assert_eq!(h.at(Tick(1)), None);
    h.record(Tick(3), 0); // older than the newest: ignored
    assert_eq!(h.at(Tick(3)), Some(&30));
}

#[test]
fn loss_rises_linearly_between_reliable_and_lost() {
    let r = Range {
        reliable: Some(3.0),
        lost: Some(7.0),
        base_loss: 0.0,
    };
    assert_eq!(r.loss(2.0), 0.0);
    assert_eq!(r.loss(5.0), 0.5);
    assert_eq!(r.loss(7.0), 1.0);
    assert_eq!(r.loss(20.0), 1.0);
}

#[test]
fn settings_are_read_from_toml_and_checked() {
    let r = Radio::parse(
        "seed = 5\nper_tick = 2\n[range]\nreliable = 3.0\nlost = 7.0\n[latency]\nfixed = 1\njitter = 2\n[[outage]]\nfrom = 200\nto = 260\n",
        "r.toml",
    )
    .unwrap();
    assert_eq!(r.seed, Some(5));
    assert_eq!(r.outages[0].uav, None);
    assert_eq!(r.outages[0].ways, Ways::Both);
    let e = Radio::parse("[range]\nreliable = 5.0\nlost = 2.0\n", "r.toml").unwrap_err();
    assert!(e.0.contains("reliable <= lost"), "{e}");
    let e = Radio::parse("[latency]\nfixd = 1\n", "r.toml").unwrap_err();
    assert!(e.0.starts_with("r.toml:2:"), "{e}");
    assert!(Radio::parse("[[outage]]\nfrom = 9\nto = 3\n", "r.toml").is_err());
    assert!(Radio::parse("[range]\nreliable = 3.0\n", "r.toml").is_err());
    // Settings survive a JSON round trip (traces carry them).
    let back: Radio = serde_json::from_str(&serde_json::to_string(&r).unwrap()).unwrap();
    assert_eq!(back, r);
}

#[test]
fn a_window_admits_each_message_once_and_only_within_its_ticks() {
    let mut w: Window<u32, &str> = Window::new(2);
    // No frame yet: only tick 0 may come.
    assert_eq!(w.admit(None, Tick(0), 0), Admit::New);
    assert_eq!(w.admit(None, Tick(1), 0), Admit::Ahead);
    let newest = Some(Tick(10));
    assert_eq!(w.admit(newest, Tick(11), 0), Admit::New);
    assert_eq!(w.admit(newest, Tick(12), 0), Admit::Ahead);
    assert_eq!(w.admit(newest, Tick(8), 1), Admit::New);
    assert_eq!(w.admit(newest, Tick(8), 1), Admit::Again);
    assert_eq!(w.admit(newest, Tick(7), 0), Admit::Stale);
    assert!(w.has(Tick(8), 1) && !w.has(Tick(8), 0));
    w.prune(Tick(11));
    assert!(!w.has(Tick(8), 1) && w.has(Tick(11), 0));
    let ticks: Vec<u32> = w.ticks(Tick(10)).map(|t| t.0).collect();
    assert_eq!(ticks, vec![8, 9, 10]);
}

#[test]
fn a_window_keeps_the_last_messages_for_re_sending() {
    let mut w: Window<u32, u32> = Window::new(2);
    for t in 0..6u32 {
        w.keep(Tick(t), t * 10);
        w.keep(Tick(t), 999); // the same tick again changes nothing
    }
    assert_eq!(w.kept().copied().collect::<Vec<_>>(), vec![30, 40, 50]);
    assert_eq!(w.last_kept(), Some(&50));
    let mut perfect: Window<u32, u32> = Window::new(0);
    perfect.keep(Tick(0), 1);
    perfect.keep(Tick(1), 2);
    assert_eq!(perfect.kept().copied().collect::<Vec<_>>(), vec![2]);
}

#[test]
fn a_range_is_finite() {
    let mut r = Radio::perfect();
    r.range.reliable = Some(3.0);
    r.range.lost = Some(f64::INFINITY);
    let e = r.validate().unwrap_err().to_string();
    assert!(e.contains("both finite"), "{e}");
    r.range.lost = Some(6.0);
    assert!(r.validate().is_ok());
}

#[test]
fn a_latency_past_the_bound_is_refused_with_the_bound() {
    let with = |fixed, jitter| Radio {
        latency: Latency { fixed, jitter },
        ..Radio::perfect()
    };
    // The sum, not each part, and without overflowing.
    for (fixed, jitter) in [
        (u32::MAX, 0),
        (0, u32::MAX),
        (u32::MAX, u32::MAX),
        (MAX_DELAY, 1),
    ] {
        let e = with(fixed, jitter).validate().unwrap_err().to_string();
        assert!(
            e.contains("fixed + jitter") && e.contains("at most 1000"),
            "{fixed},{jitter}: {e}"
        );
    }
    assert!(with(MAX_DELAY - 400, 400).validate().is_ok());
    let e = Radio::parse("[latency]\nfixed = 4294967295\n", "r.toml").unwrap_err();
    assert!(e.0.starts_with("r.toml: latency:"), "{e}");
    assert!(!e.to_string().contains('\n'), "{e}");
}

#[test]
fn windows_of_unchecked_settings_reserve_no_memory_for_the_whole_delay() {
    // Settings built without the check: a huge delay must not reserve (and
    // abort on) gigabytes up front.
    let mut w: Window<u32, [u64; 4]> = Window::new(u32::MAX);
    w.keep(Tick(0), [0; 4]);
    assert_eq!(w.kept().count(), 1);
    let mut h: History<[u64; 4]> = History::new(usize::MAX);
    h.record(Tick(0), [1; 4]);
    assert_eq!(h.at(Tick(0)), Some(&[1; 4]));
    let r = Radio {
        latency: Latency {
            fixed: u32::MAX,
            jitter: 0,
        },
        ..Radio::perfect()
    };
    let f = r.deliver(0, UavId(0), Direction::Down, Tick(5), 0, BASE, BASE);
    assert_eq!(f, Fate::Arrives(Tick(u32::MAX)));
}

#[test]
fn a_radio_file_larger_than_the_input_cap_is_refused() {
    let e = Radio::load(std::path::Path::new("/dev/zero")).unwrap_err();
    assert_eq!(
        e.to_string(),
        "radio: /dev/zero: larger than 16 MiB: not an input file"
    );
}
