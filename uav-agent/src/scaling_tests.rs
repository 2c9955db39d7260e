//! Large maps, the controller cache, lazy agents and cancellation.

use crate::agent::verify_controllers;
use crate::artifact;
use crate::cache::{self, Outcome};
use crate::controllers::{
    ControllerKind, Controllers, lazy_synthesized, synthesize, synthesize_watched,
};
use crate::error::Error;
use crate::spec::Inputs;
use crate::synth::{Unwatched, Watch, chain_goals, workers};
use crate::test_util::ring_map;
use messages::{Cell, Map, UavState, Water};
use std::path::PathBuf;

/// A fresh folder under the system's temp dir (never the user's cache).
fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("uav-agent-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn generated(side: u8) -> Map {
    messages::model::generate::generate(messages::model::generate::Spec {
        side,
        fires: 4,
        seed: 7,
    })
    .expect("a generated scenario")
    .map
}

#[test]
fn every_receding_horizon_chain_of_a_generated_24x24_map_passes_the_verifier() {
    let map = generated(24);
    let c = synthesize(&map, ControllerKind::Rh).expect("synthesis");
    let checked = verify_controllers(&c, workers()).expect("every chain verified");
    assert_eq!(checked.goals, chain_goals(&map).len());
    // The region games range over their bands: the tables cover far less
    // than a region count times Phi.
    let tables = c.tables();
    let chains: Vec<_> = tables.rh.iter().flatten().flatten().collect();
    let entries: usize = chains
        .iter()
        .flat_map(|ch| &ch.regions)
        .map(crate::table::Packed::len)
        .sum();
    let regions: usize = chains.iter().map(|ch| ch.regions.len()).sum();
    assert!(
        entries * 3 < regions * c.poses().len(),
        "{entries} entries over {regions} regions of {} poses",
        c.poses().len()
    );
}

#[test]
fn the_cache_is_hit_on_a_second_run_and_rebuilt_after_damage() {
    let dir = temp_dir("cache");
    let m = ring_map();
    for kind in [ControllerKind::Whole, ControllerKind::Rh] {
        let path = cache::entry_path(&dir, &m, kind);
        let (first, o) = cache::controllers(&m, kind, Some(&dir), 1, &Unwatched).expect("made");
        assert_eq!(o, Outcome::Stored(path.clone()));
        let (second, o) = cache::controllers(&m, kind, Some(&dir), 1, &Unwatched).expect("hit");
        assert_eq!(o, Outcome::Hit(path.clone()));
        assert_eq!(second.tables(), first.tables());
        // One flipped byte near the end (inside a goal's entry).
        let mut bytes = std::fs::read(&path).expect("read");
        let n = bytes.len();
        bytes[n - 3] ^= 0x10;
        std::fs::write(&path, &bytes).expect("write");
        let (third, o) = cache::controllers(&m, kind, Some(&dir), 1, &Unwatched).expect("rebuilt");
        let Outcome::Rebuilt(p, why) = &o else {
            panic!("{o:?}")
        };
        assert_eq!(p, &path);
        assert!(why.contains("checksum"), "{why}");
        assert!(o.notice().expect("a notice").lines().count() == 1);
        assert_eq!(third.tables(), first.tables());
        assert!(matches!(
            cache::controllers(&m, kind, Some(&dir), 1, &Unwatched)
                .expect("hit")
                .1,
            Outcome::Hit(_)
        ));
    }
    // A file of another map under this map's name is refused and rebuilt.
    let other = crate::test_util::tiny_map();
    let path = cache::entry_path(&dir, &m, ControllerKind::Whole);
    let foreign = synthesize(&other, ControllerKind::Whole).expect("tiny");
    artifact::save(&path, &other, &foreign.tables()).expect("save");
    let o = cache::controllers(&m, ControllerKind::Whole, Some(&dir), 1, &Unwatched)
        .expect("rebuilt")
        .1;
    assert!(
        matches!(&o, Outcome::Rebuilt(_, why) if why.contains("another map")),
        "{o:?}"
    );
    // No temporary file is left beside the entries.
    let names: Vec<String> = std::fs::read_dir(&dir)
        .expect("list")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
    assert!(names.iter().all(|n| n.ends_with(".uavctl")), "{names:?}");
    std::fs::remove_dir_all(&dir).expect("clean up");
}

/// Flies `ctrl` a few calm ticks towards `goal` from a pose next to the base.
fn fly(ctrl: &Controllers, goal: Cell) {
    let (cell, heading) = ctrl.poses().get(0);
    let mut s = UavState {
        cell,
        heading,
        water: Water::FULL,
    };
    let mut mem = crate::controllers::Memory::default();
    for _ in 0..3 {
        let st = ctrl.step(mem, Inputs::default(), s, Some(goal));
        (s, mem) = (st.next, st.memory);
    }
}

#[test]
fn an_agent_for_one_goal_loads_or_synthesizes_only_that_goal() {
    let dir = temp_dir("lazy");
    let m = ring_map();
    let g = Cell::new(3, 3);
    for kind in [ControllerKind::Whole, ControllerKind::Rh] {
        let path = dir.join("ring.uavctl");
        let full = synthesize(&m, kind).expect("made");
        artifact::save(&path, &m, &full.tables()).expect("save");
        let from_file = artifact::open_lazy(&path, &m, kind).expect("header");
        assert!(from_file.loaded_goals().is_empty());
        fly(&from_file, g);
        assert_eq!(from_file.loaded_goals(), vec![g], "{kind:?}");
        let made = lazy_synthesized(&m, kind);
        fly(&made, g);
        assert_eq!(made.loaded_goals(), vec![g], "{kind:?}");
        // What it loaded is what the full runtime holds.
        for c in [&from_file, &made] {
            assert_eq!(c.goal_table(g), full.goal_table(g));
        }
    }
    std::fs::remove_dir_all(&dir).expect("clean up");
}

/// Stops after `after` goals.
struct StopAfter {
    after: usize,
    done: std::sync::atomic::AtomicUsize,
}

impl Watch for StopAfter {
    fn progress(&self, done: usize, _: usize) {
        self.done
            .fetch_max(done, std::sync::atomic::Ordering::Relaxed);
    }
    fn cancelled(&self) -> bool {
        self.done.load(std::sync::atomic::Ordering::Relaxed) >= self.after
    }
}

#[test]
fn a_cancelled_synthesis_stops_between_goals_and_caches_nothing() {
    let dir = temp_dir("cancel");
    let m = Map::default_map();
    for kind in [ControllerKind::Whole, ControllerKind::Rh] {
        let w = StopAfter {
            after: 3,
            done: Default::default(),
        };
        let e = synthesize_watched(&m, kind, 1, &w).unwrap_err();
        assert!(matches!(e, Error::Cancelled), "{e}");
        assert_eq!(w.done.load(std::sync::atomic::Ordering::Relaxed), 3);
        let w = StopAfter {
            after: 3,
            done: Default::default(),
        };
        let e = cache::controllers(&m, kind, Some(&dir), 1, &w).unwrap_err();
        assert!(matches!(e, Error::Cancelled), "{e}");
    }
    assert_eq!(std::fs::read_dir(&dir).expect("list").count(), 0);
    std::fs::remove_dir_all(&dir).expect("clean up");
}
