//! Golden bytes pin the wire format: postcard is positional, so a failure
//! here means a migration is required (bump `WIRE_VERSION` and tell every
//! deployed process), not "update the vector". Field values are asymmetric so
//! that any reordering of fields shows up: the numbers all differ, and a
//! message with several flags has a second vector (`*_flags`) so that, over
//! the two, no two flags take the same values (a swapped pair of bools
//! changes the bytes).

use messages::wire::Versioned;
use messages::wire::base_to_uav::Orders;
use messages::wire::uav_to_base::Telemetry;
use messages::wire::uav_to_world::Move;
use messages::wire::view::{BaseStates, BaseView, WorldState, WorldStates, WorldView};
use messages::wire::world_to_all::{Burning, Fire, StopSignal, UavSense, UavTick, WorldTick};
use messages::{
    Cell, DecodeError, Heading, Intensity, Tick, UavId, UavState, WIRE_VERSION, Water, decode,
    encode,
};
use proptest::prelude::*;
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::fmt::Debug;

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn state() -> UavState {
    UavState {
        cell: Cell::new(2, 7),
        heading: Heading::W,
        water: Water(3),
    }
}

fn tick_msg() -> WorldTick {
    WorldTick {
        wire_version: WIRE_VERSION,
        tick: Tick(300),
        uavs: vec![UavSense {
            uav: UavId(5),
            state: state(),
            stop_signal: StopSignal(true),
            fire: Fire(false),
            landed: true,
            online: true,
        }],
        burning: vec![Burning {
            cell: Cell::new(6, 1),
            intensity: Intensity::High,
        }],
        fuel: 290,
        done: false,
    }
}

fn uav_tick() -> UavTick {
    UavTick {
        wire_version: WIRE_VERSION,
        tick: Tick(300),
        sense: tick_msg().uavs[0],
        fleet: 1,
        done: false,
    }
}

fn orders() -> Orders {
    Orders {
        wire_version: WIRE_VERSION,
        tick: Tick(1000),
        uav: UavId(9),
        goal: Cell::new(8, 3),
        drop_water: true,
    }
}

fn mv() -> Move {
    Move {
        wire_version: WIRE_VERSION,
        tick: Tick(129),
        uav: UavId(4),
        next: state(),
        dropped: true,
    }
}

fn telemetry() -> Telemetry {
    Telemetry {
        wire_version: WIRE_VERSION,
        tick: Tick(65),
        uav: UavId(1),
        state: state(),
        goal: Some(Cell::new(5, 6)),
        entered_goal: true,
        stop_signal: false,
        landed: false,
    }
}

/// The tick frame again, with two UAVs: over the two, its flags take the
/// values stop (1,0), fire (0,1), landed (0,0), online (1,1), and `done` is
/// on, where `tick_msg` has it off.
fn tick_msg_flags() -> WorldTick {
    let sense = |uav, stop, fire| UavSense {
        uav: UavId(uav),
        state: state(),
        stop_signal: StopSignal(stop),
        fire: Fire(fire),
        landed: false,
        online: true,
    };
    WorldTick {
        uavs: vec![sense(6, true, false), sense(8, false, true)],
        done: true,
        ..tick_msg()
    }
}

/// Telemetry again: over the two vectors entered_goal is (1,0), stop_signal
/// (0,1) and landed (0,0).
fn telemetry_flags() -> Telemetry {
    Telemetry {
        entered_goal: false,
        stop_signal: true,
        ..telemetry()
    }
}

/// The world's view sample: the tick frame, the map's letters and its four
/// counts (all different).
fn world_view() -> WorldView {
    WorldView {
        wire_version: WIRE_VERSION,
        frame: tick_msg(),
        cells: "#.LxB_".into(),
        drops: 11,
        engine_failures: 3,
        put_out: 150,
        burnt_out: 42,
    }
}

/// The base's view sample: a UAV without a goal between two with one.
fn base_view() -> BaseView {
    BaseView {
        wire_version: WIRE_VERSION,
        tick: Tick(520),
        goals: vec![None, Some(Cell::new(4, 9)), Some(Cell::new(0, 2))],
    }
}

/// One message's golden vector: the hex of its encoding, the hex it must
/// be, and whether the encoding decodes to the message (`Err`: what it
/// decoded to instead).
struct Pinned {
    name: &'static str,
    hex: String,
    golden: &'static str,
    round_trip: Result<(), String>,
}

fn pinned<T>(name: &'static str, msg: T, golden: &'static str) -> Pinned
where
    T: Serialize + DeserializeOwned + Versioned + PartialEq + Debug,
{
    let bytes = encode(&msg);
    let round_trip = match decode::<T>(&bytes) {
        Ok(back) if back == msg => Ok(()),
        other => Err(format!("{other:?}, not {msg:?}")),
    };
    Pinned {
        name,
        hex: hex(&bytes),
        golden,
        round_trip,
    }
}

/// Every message type's vectors. The tick frame: 02 version | ac02 tick
/// 300 (varint) | 01 one UAV: 05 id, 02 07 cell, 03 heading W, 03 water,
/// 01 stop, 00 fire, 01 landed, 01 online | 01 one fire: 06 01 cell, 02
/// High | a202 fuel 290 | 00 not done. A UAV's part of it: 02 version |
/// ac02 tick | that UAV | 01 fleet of one | 00 not done. Orders: 02
/// version | e807 tick 1000 | 09 uav | 08 03 goal | 01 DropWater on. The
/// world's view: 02 version | the
/// tick frame above | 06 "#.LxB_" | 0b drops 11 | 03 engine failures |
/// 9601 put out 150 | 2a burnt out 42. The base's view: 02 version | 8804
/// tick 520 | 03 goals: 00 none, 01 04 09, 01 00 02. A recorder's batches:
/// 02 version | 01 one state | the view above (and for the world's, 05
/// moves refused).
fn golden() -> [Pinned; 11] {
    [
        pinned(
            "tick frame",
            tick_msg(),
            "02ac020105020703030100010101060102a20200",
        ),
        pinned(
            "tick frame, flags",
            tick_msg_flags(),
            "02ac020206020703030100000108020703030001000101060102a20201",
        ),
        pinned("uav's tick", uav_tick(), "02ac020502070303010001010100"),
        pinned("orders", orders(), "02e80709080301"),
        pinned("move", mv(), "028101040207030301"),
        pinned("telemetry", telemetry(), "02410102070303010506010000"),
        pinned(
            "telemetry, flags",
            telemetry_flags(),
            "02410102070303010506000100",
        ),
        pinned(
            "world view",
            world_view(),
            "0202ac020105020703030100010101060102a2020006232e4c78425f0b0396012a",
        ),
        pinned("base view", base_view(), "0288040300010409010002"),
        pinned(
            "world states",
            WorldStates {
                wire_version: WIRE_VERSION,
                states: vec![WorldState {
                    view: world_view(),
                    refused: 5,
                }],
            },
            "02010202ac020105020703030100010101060102a2020006232e4c78425f0b0396012a05",
        ),
        pinned(
            "base states",
            BaseStates {
                wire_version: WIRE_VERSION,
                states: vec![base_view()],
            },
            "02010288040300010409010002",
        ),
    ]
}

#[test]
fn every_message_s_bytes_are_pinned() {
    for p in golden() {
        assert_eq!(p.hex, p.golden, "{}", p.name);
    }
}

#[test]
fn every_message_round_trips() {
    for p in golden() {
        assert_eq!(p.round_trip, Ok(()), "{}", p.name);
    }
}

/// Ids below 128 are one byte, as when an id was a `u8` (so every vector
/// above is unchanged); the largest fleet's ids are two.
#[test]
fn a_uav_id_is_a_varint() {
    let mut o = orders();
    o.uav = UavId(1023);
    assert_eq!(hex(&encode(&o)), "02e807ff07080301");
    assert_eq!(decode::<Orders>(&encode(&o)), Ok(o));
}

#[test]
fn trailing_bytes_are_refused() {
    let mut b = encode(&orders());
    b.push(0);
    assert_eq!(decode::<Orders>(&b), Err(DecodeError::TrailingBytes(1)));
}

#[test]
fn another_wire_version_is_refused() {
    let mut o = orders();
    o.wire_version = WIRE_VERSION + 1;
    assert_eq!(
        decode::<Orders>(&encode(&o)),
        Err(DecodeError::Version {
            found: WIRE_VERSION + 1,
            expected: WIRE_VERSION
        })
    );
}

/// A later version's orders, had they dropped the `uav` field (shorter)
/// or added a priority (longer): its version must be what is refused, not
/// its layout.
#[derive(Serialize)]
struct OrdersShorter {
    wire_version: u16,
    tick: Tick,
    goal: Cell,
}

#[derive(Serialize)]
struct OrdersLonger {
    wire_version: u16,
    tick: Tick,
    uav: UavId,
    goal: Cell,
    drop_water: bool,
    priority: u8,
}

/// What decoding a message of the next version gives.
fn mismatch<T>() -> Result<T, DecodeError> {
    Err(DecodeError::Version {
        found: WIRE_VERSION + 1,
        expected: WIRE_VERSION,
    })
}

#[test]
fn another_version_with_another_layout_is_a_version_mismatch() {
    let newer = WIRE_VERSION + 1;
    let shorter = encode(&OrdersShorter {
        wire_version: newer,
        tick: Tick(1000),
        goal: Cell::new(8, 3),
    });
    assert_eq!(decode::<Orders>(&shorter), mismatch());
    let longer = encode(&OrdersLonger {
        wire_version: newer,
        tick: Tick(1000),
        uav: UavId(9),
        goal: Cell::new(8, 3),
        drop_water: true,
        priority: 2,
    });
    assert_eq!(decode::<Orders>(&longer), mismatch());
    // A frame of a later version that cut its list of UAVs short.
    let frame = [&encode(&newer)[..], &[0xac, 0x02, 0x05]].concat();
    assert_eq!(decode::<WorldTick>(&frame), mismatch());
}

#[test]
fn a_truncated_message_is_malformed() {
    let b = encode(&tick_msg());
    for n in 0..b.len() {
        assert!(
            matches!(decode::<WorldTick>(&b[..n]), Err(DecodeError::Malformed(_))),
            "prefix of {n} bytes"
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn decoding_arbitrary_bytes_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..256)) {
        let _ = decode::<WorldTick>(&bytes);
        let _ = decode::<UavTick>(&bytes);
        let _ = decode::<Orders>(&bytes);
        let _ = decode::<Move>(&bytes);
        let _ = decode::<Telemetry>(&bytes);
        let _ = decode::<WorldView>(&bytes);
        let _ = decode::<BaseView>(&bytes);
    }

    #[test]
    fn moves_round_trip(tick in any::<u32>(), uav in 0u16..1024, x in any::<u8>(), y in any::<u8>(),
                        h in 0usize..4, w in 0u8..=4, dropped in any::<bool>()) {
        let m = Move {
            wire_version: WIRE_VERSION,
            tick: Tick(tick),
            uav: UavId(uav),
            next: UavState { cell: Cell::new(x, y), heading: Heading::from_index(h).unwrap(), water: Water(w) },
            dropped,
        };
        prop_assert_eq!(decode::<Move>(&encode(&m)), Ok(m));
    }
}
