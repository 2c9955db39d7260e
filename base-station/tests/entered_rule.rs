//! DESIGN 8's "entered its goal since it was assigned" is kept at both ends:
//! the drone keeps it as it flies (`GoalMemory`), and the base infers it from
//! the world's frames (each UAV's change of cell since the last frame). Both
//! go through the one rule in `messages`, `GoalMemory::moved`, and this
//! test drives real missions (the world and the agents' cores, engine
//! failures on) and checks that the two ends agree on every tick.
//!
//! Why not `launch::sim`: launch depends on base-station, so using it here
//! would be a dependency cycle; the world and the agents are all the loop
//! needs, and this test runs the same steps as the simulator's no-radio path.

use base_station::{Base, Mode, UavMemory};
use messages::Scenario;
use messages::wire::uav_to_base::GoalMemory;
use messages::wire::uav_to_world::Move;
use std::sync::Arc;
use uav_agent::agent::Agent;
use uav_agent::controllers::{ControllerKind, lazy_synthesized};

/// What happened over a mission, to show the test saw each side of the rule.
#[derive(Debug, Default)]
struct Seen {
    ticks: u32,
    enterings: u32,
    reassigned_after_entering: u32,
    landed: u32,
}

/// Runs `scenario` with `uavs` UAVs to its end, checking after each tick's
/// allocation that the base's memory of every UAV equals the drone's own.
fn agree_on_every_tick(scenario: &Scenario, uavs: u16, mode: Mode, seed: u64) -> Seen {
    let map = &scenario.map;
    let ctrl = lazy_synthesized(map, ControllerKind::Whole);
    let mut world = fire_world::World::new(scenario, uavs, seed);
    let mut base = Base::new(map, mode, uavs);
    let mut agents: Vec<Agent> = (0..uavs).map(|_| Agent::new(Arc::clone(&ctrl))).collect();
    let mut drones = vec![GoalMemory::default(); usize::from(uavs)];
    let mut frame = world.begin_tick();
    let mut seen = Seen::default();
    while !frame.done {
        let orders = base.on_tick(&frame);
        let mut moves: Vec<Option<Move>> = Vec::with_capacity(orders.len());
        for ((o, sense), (agent, drone)) in orders
            .iter()
            .zip(&frame.uavs)
            .zip(agents.iter_mut().zip(drones.iter_mut()))
        {
            let before = *drone;
            drone.assign(o.goal);
            if before.entered() && before.goal() != drone.goal() {
                seen.reassigned_after_entering += 1;
            }
            let at_base = base.memory(o.uav).expect("one memory per UAV");
            assert_eq!(
                at_base,
                UavMemory::from(*drone),
                "tick {}: UAV {} (base, drone)",
                frame.tick.0,
                o.uav.0
            );
            seen.landed += u32::from(sense.landed);
            let mv = agent.decide(frame.tick, sense, Some(o.goal), o.drop_water);
            // The drone's side of the one rule: from where it is to where it
            // goes (a Stop keeps the cell; every move changes it, DESIGN 3).
            let was = drone.entered();
            drone.moved(sense.state.cell, mv.next.cell);
            seen.enterings += u32::from(!was && drone.entered());
            moves.push(Some(mv));
        }
        world.apply(&moves);
        world.begin_tick_into(&mut frame);
        seen.ticks += 1;
    }
    seen
}

#[test]
fn the_base_and_the_drones_agree_on_entered_on_every_tick_of_a_mission() {
    let mut s = Scenario::load("S1").unwrap();
    // Frequent failures, so that landed UAVs (no entering) and take-offs
    // are part of the run, not just flying ones.
    s.params.p_fail = 0.05;
    s.params.max_ticks = 3000;
    for mode in [Mode::Sync, Mode::NonSync] {
        let seen = agree_on_every_tick(&s, 3, mode, 7);
        assert!(seen.ticks > 100, "{mode}: {seen:?}");
        assert!(seen.enterings > 10, "{mode}: {seen:?}");
        assert!(seen.reassigned_after_entering > 0, "{mode}: {seen:?}");
        assert!(seen.landed > 0, "{mode}: {seen:?}");
    }
}
