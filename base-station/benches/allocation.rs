//! One allocation for 5, 20 and 50 fires with 10 UAVs, recorded
//! in BENCHMARKS.md:
//! - `cached`: the burning set is unchanged since the last tick, as on most
//!   ticks of a run ([`Base::allocate_from_into`], and the frame path
//!   [`Base::on_tick_into`]);
//! - `uncached`: five sets in turn through a cache of four, so every call
//!   runs K-means and the elbow;
//! - `explained`: the pure [`base_station::allocate`], which validates,
//!   clusters afresh and records every cost (the CLI's path).
//!
//! - `large`: 200 burning cells and 100 UAVs on a generated 64x64 map,
//!   cached and uncached, both modes.
//!
//! Run: `cargo bench -p base-station --bench allocation`.

#[path = "../tests/support/fixtures.rs"]
mod fixtures;

use base_station::{Base, CLUSTER_CACHE_CAPACITY, Mode, UavReport, allocate};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use messages::wire::world_to_all::Burning;
use messages::{Map, Tick};
use std::hint::black_box;
use std::time::Duration;

const SIZES: [usize; 3] = [5, 20, 50];

fn allocation(c: &mut Criterion) {
    let map = Map::default_map();
    let mut g = c.benchmark_group("allocation");
    for n in SIZES {
        let fires = fixtures::fires(n);
        let uavs = fixtures::fleet(&fires);
        let mut out = Vec::new();

        let mut base = Base::new(&map, Mode::NonSync, fixtures::UAVS as u16);
        g.bench_with_input(BenchmarkId::new("cached", n), &n, |b, _| {
            b.iter(|| {
                base.allocate_from_into(Tick(1), black_box(&fires), black_box(&uavs), &mut out);
                black_box(&out);
            })
        });

        let f = fixtures::frame(1, &fires, &uavs);
        let mut base = Base::new(&map, Mode::NonSync, fixtures::UAVS as u16);
        g.bench_with_input(BenchmarkId::new("cached_frame", n), &n, |b, _| {
            b.iter(|| {
                base.on_tick_into(black_box(&f), &mut out);
                black_box(&out);
            })
        });

        uncached(
            &mut g,
            BenchmarkId::new("uncached", n),
            Base::new(&map, Mode::NonSync, fixtures::UAVS as u16),
            &fires,
            &uavs,
        );

        g.bench_with_input(BenchmarkId::new("explained", n), &n, |b, _| {
            b.iter(|| allocate(&map, black_box(&fires), black_box(&uavs), Mode::NonSync))
        });
    }
    g.finish();
}

/// One allocation on a burning set the cluster cache has not seen: the
/// sets cycle through one more variant than the cache holds.
fn uncached(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    id: BenchmarkId,
    mut base: Base,
    fires: &[Burning],
    uavs: &[UavReport],
) {
    let sets: Vec<Vec<Burning>> = (0..=CLUSTER_CACHE_CAPACITY)
        .map(|v| fixtures::variant(fires, v))
        .collect();
    let mut out = Vec::new();
    let mut next = 0;
    g.bench_function(id, |b| {
        b.iter(|| {
            next = (next + 1) % sets.len();
            base.allocate_from_into(Tick(1), black_box(&sets[next]), black_box(uavs), &mut out);
            black_box(&out);
        })
    });
    assert_eq!(
        base.cache_stats().hits,
        0,
        "the uncached bench must miss every time"
    );
}

/// A large world: 200 burning cells and 100 UAVs on a generated 64x64 map
/// (`launch scenarios --generate --size 64 --fires 200 --seed 1`).
fn large(c: &mut Criterion) {
    const FIRES: u16 = 200;
    const UAVS: usize = 100;
    let s = messages::model::generate::generate(messages::model::generate::Spec {
        side: 64,
        fires: FIRES,
        seed: 1,
    })
    .expect("a 64x64 map has room for 200 fires");
    let fires: Vec<Burning> = s.fires.iter().map(Burning::from).collect();
    let uavs = fixtures::spread_fleet(&s.map, &fires, UAVS);
    let mut out = Vec::new();
    let mut g = c.benchmark_group("allocation_64x64_200_fires_100_uavs");
    for mode in [Mode::Sync, Mode::NonSync] {
        let name = format!("{mode:?}").to_lowercase();
        let mut base = Base::new(&s.map, mode, UAVS as u16);
        g.bench_function(BenchmarkId::new("cached", &name), |b| {
            b.iter(|| {
                base.allocate_from_into(Tick(1), black_box(&fires), black_box(&uavs), &mut out);
                black_box(&out);
            })
        });
        uncached(
            &mut g,
            BenchmarkId::new("uncached", &name),
            Base::new(&s.map, mode, UAVS as u16),
            &fires,
            &uavs,
        );
    }
    g.finish();
}

criterion_group! {
    name = benches;
    // Modest settings: the machine has two cores shared with other builds.
    config = Criterion::default()
        .sample_size(30)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = allocation, large
}
criterion_main!(benches);
