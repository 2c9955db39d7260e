//! The experiments allocate every tick for tens of millions of ticks: once
//! its buffers have grown, a cached allocation must not touch the heap.

#[path = "support/fixtures.rs"]
mod fixtures;

use base_station::{Base, Mode, Order};
use messages::{Map, Tick};

#[test]
fn a_cached_allocation_allocates_nothing() {
    for mode in [Mode::Sync, Mode::NonSync] {
        for n in [1, 5, 20, 50] {
            let fires = fixtures::fires(n);
            let uavs = fixtures::fleet(&fires);
            let mut base = Base::new(&Map::default_map(), mode, fixtures::UAVS as u16);
            let mut out: Vec<Order> = Vec::new();
            // The first tick misses and grows the buffers (which shows the
            // counter counts).
            let warm_up = allocation_counter::measure(|| {
                base.allocate_from_into(Tick(0), &fires, &uavs, &mut out);
            });
            assert!(warm_up.count_total > 0);
            let info = allocation_counter::measure(|| {
                for t in 1..50 {
                    base.allocate_from_into(Tick(t), &fires, &uavs, &mut out);
                }
            });
            assert_eq!(info.count_total, 0, "{mode} with {n} fires: {info:?}");
            // The frame path too.
            let f = fixtures::frame(50, &fires, &uavs);
            base.on_tick_into(&f, &mut out);
            let info = allocation_counter::measure(|| {
                for _ in 0..10 {
                    base.on_tick_into(&f, &mut out);
                }
            });
            assert_eq!(
                info.count_total, 0,
                "{mode} frame path with {n} fires: {info:?}"
            );
            assert_eq!(base.cache_stats().misses, 1);
        }
    }
}

#[test]
fn a_cache_miss_rebuilds_in_place_once_the_cache_is_full() {
    // Five sets cycling through a cache of four: every allocation misses.
    let fires = fixtures::fires(20);
    let sets: Vec<_> = (0..5).map(|v| fixtures::variant(&fires, v)).collect();
    let uavs = fixtures::fleet(&fires);
    let mut base = Base::new(&Map::default_map(), Mode::NonSync, fixtures::UAVS as u16);
    let mut out = Vec::new();
    for (t, s) in sets.iter().cycle().take(10).enumerate() {
        base.allocate_from_into(Tick(t as u32), s, &uavs, &mut out);
    }
    let info = allocation_counter::measure(|| {
        for (t, s) in sets.iter().cycle().take(50).enumerate() {
            base.allocate_from_into(Tick(t as u32), s, &uavs, &mut out);
        }
    });
    assert_eq!(base.cache_stats().hits, 0);
    assert_eq!(info.count_total, 0, "{info:?}");
}
