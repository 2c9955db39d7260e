//! Properties of the allocation over random burning sets and fleets on the
//! default map: one goal per available UAV, a UAV for every
//! cluster when there are enough, independence from input order,
//! determinism, and the cached core agreeing with the pure entry point.

use base_station::{Allocation, Base, Mode, UavReport, allocate};
use messages::wire::world_to_all::Burning;
use messages::{Cell, Intensity, Map, Tick, UavId};
use proptest::prelude::*;

fn map() -> Map {
    Map::default_map()
}

fn forest() -> Vec<Cell> {
    map().forest_cells().collect()
}

fn flyable() -> Vec<Cell> {
    let m = map();
    m.cells().filter(|&c| m.is_flyable(c)).collect()
}

/// Any subset of the 50 forest cells, each at any intensity.
fn burning() -> impl Strategy<Value = Vec<Burning>> {
    let cells = forest();
    let n = cells.len();
    (
        proptest::sample::subsequence(cells, 0..=n),
        proptest::collection::vec(0..3usize, n),
    )
        .prop_map(|(cells, levels)| {
            cells
                .into_iter()
                .zip(levels)
                .map(|(cell, l)| Burning {
                    cell,
                    intensity: Intensity::ALL[l],
                })
                .collect()
        })
}

/// 1 to 10 UAVs anywhere flyable, with or without a goal, some landed.
fn fleet() -> impl Strategy<Value = Vec<UavReport>> {
    let cells = flyable();
    let forest = forest();
    proptest::collection::vec(
        (
            proptest::sample::select(cells),
            proptest::option::of(proptest::sample::select(forest)),
            any::<bool>(),
            proptest::bool::weighted(0.8),
        ),
        1..=10,
    )
    .prop_map(|v| {
        v.into_iter()
            .enumerate()
            .map(|(i, (cell, goal, entered, available))| {
                let mut r = UavReport::new(UavId(i as u16), cell);
                if let Some(g) = goal {
                    r = r.with_goal(g, entered);
                }
                r.available = available;
                r
            })
            .collect()
    })
}

fn mode() -> impl Strategy<Value = Mode> {
    prop_oneof![Just(Mode::Sync), Just(Mode::NonSync)]
}

fn run(fires: &[Burning], uavs: &[UavReport], mode: Mode) -> Allocation {
    allocate(&map(), fires, uavs, mode).expect("generated input is valid")
}

proptest! {
    #[test]
    fn always_every_available_uav_gets_exactly_one_goal(fires in burning(), uavs in fleet(), mode in mode()) {
        let a = run(&fires, &uavs, mode);
        let orders = a.orders();
        let ids: Vec<UavId> = orders.iter().map(|o| o.uav).collect();
        let want: Vec<UavId> = UavId::fleet(u16::try_from(uavs.len()).unwrap()).collect();
        prop_assert_eq!(ids, want);
        let base = map().base();
        for (o, r) in orders.iter().zip(&uavs) {
            if !r.available {
                prop_assert_eq!(o.goal, r.goal.unwrap_or(base));
                prop_assert_eq!(o.drop_water, r.goal.is_some());
            } else if fires.is_empty() {
                prop_assert_eq!((o.goal, o.drop_water), (base, false));
            } else {
                prop_assert!(fires.iter().any(|f| f.cell == o.goal), "{:?} is no fire", o.goal);
                prop_assert!(o.drop_water);
                // And it belongs to exactly one cluster, the one holding its goal.
                let holders: Vec<usize> = a.clusters.iter().enumerate()
                    .filter(|(_, c)| c.uavs.contains(&o.uav)).map(|(i, _)| i).collect();
                prop_assert_eq!(holders.len(), 1);
                prop_assert!(a.clusters[holders[0]].members.iter().any(|f| f.cell == o.goal));
            }
        }
    }

    #[test]
    fn always_every_cluster_gets_a_uav_when_there_are_enough(fires in burning(), uavs in fleet(), mode in mode()) {
        let a = run(&fires, &uavs, mode);
        let available = uavs.iter().filter(|r| r.available).count();
        let shares: u32 = a.clusters.iter().map(|c| c.share).sum();
        if !a.clusters.is_empty() {
            prop_assert_eq!(shares as usize, available);
        }
        for c in &a.clusters {
            prop_assert_eq!(c.share as usize, c.uavs.len());
            if available >= a.clusters.len() {
                prop_assert!(!c.uavs.is_empty());
            }
        }
        prop_assert!(a.clusters.len() <= 8);
    }

    #[test]
    fn always_the_answer_ignores_the_order_of_fires_and_uavs(
        (fires, shuffled_fires) in burning().prop_flat_map(|f| (Just(f.clone()), Just(f).prop_shuffle())),
        (uavs, shuffled_uavs) in fleet().prop_flat_map(|u| (Just(u.clone()), Just(u).prop_shuffle())),
        mode in mode(),
    ) {
        prop_assert_eq!(run(&fires, &uavs, mode), run(&shuffled_fires, &shuffled_uavs, mode));
    }

    #[test]
    fn always_the_same_input_gives_the_same_output(fires in burning(), uavs in fleet(), mode in mode()) {
        prop_assert_eq!(run(&fires, &uavs, mode), run(&fires, &uavs, mode));
    }

    #[test]
    fn always_sync_sends_a_cluster_to_one_fire_and_nonsync_spreads_it(fires in burning(), uavs in fleet()) {
        let sync = run(&fires, &uavs, Mode::Sync);
        let non = run(&fires, &uavs, Mode::NonSync);
        for c in &sync.clusters {
            let mut g: Vec<Cell> = c.uavs.iter().map(|u| sync.assignments[usize::from(u.0)].goal).collect();
            g.dedup();
            prop_assert!(g.len() <= 1);
        }
        for c in &non.clusters {
            let mut g: Vec<Cell> = c.uavs.iter().map(|u| non.assignments[usize::from(u.0)].goal).collect();
            g.sort();
            g.dedup();
            prop_assert_eq!(g.len(), c.uavs.len().min(c.members.len()));
        }
    }

    #[test]
    fn always_the_cached_core_agrees_with_the_pure_entry_point(
        sets in proptest::collection::vec(burning(), 1..4),
        ticks in proptest::collection::vec((0..4usize, fleet()), 1..12),
        mode in mode(),
    ) {
        // Burning sets come back tick after tick, so most ticks hit the cache.
        let mut base = Base::new(&map(), mode, 10);
        for (t, (set, uavs)) in ticks.iter().enumerate() {
            let fires = &sets[set % sets.len()];
            let got = base.allocate_from(Tick(t as u32), fires, uavs);
            let want = run(fires, uavs, mode).orders();
            // The base answers for all ten UAVs; the missing ones keep their goal.
            prop_assert_eq!(&got[..uavs.len()], &want[..]);
        }
    }
}
