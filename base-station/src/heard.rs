//! The newest telemetry of each UAV, as an allocator keeps it: the base
//! (to resume from) and a drone allocating for itself (to allocate from).

use messages::UavId;
use messages::wire::uav_to_base::Telemetry;
use messages::wire::world_to_all::WorldTick;

/// Each UAV's newest telemetry, by id.
#[derive(Debug, Clone)]
pub struct Heard(Vec<Option<Telemetry>>);

impl Heard {
    /// Nothing heard yet of `uavs` UAVs.
    pub fn new(uavs: u16) -> Heard {
        Heard(vec![None; usize::from(uavs)])
    }

    /// Keeps `t` if it is the newest of its UAV; false for a UAV beyond
    /// the fleet.
    pub fn hear(&mut self, t: Telemetry) -> bool {
        let Some(held) = self.0.get_mut(usize::from(t.uav.0)) else {
            return false;
        };
        if held.is_none_or(|h| h.tick <= t.tick) {
            *held = Some(t);
        }
        true
    }

    /// How many UAVs online in `frame` have said nothing of its tick (or
    /// a later one) yet.
    pub fn missing(&self, frame: &WorldTick) -> u32 {
        let not_in = frame
            .uavs
            .iter()
            .filter(|u| u.online)
            .filter(|u| self.of(u.uav).is_none_or(|t| t.tick < frame.tick));
        not_in.count() as u32
    }

    /// The newest telemetry of `uav`.
    pub fn of(&self, uav: UavId) -> Option<Telemetry> {
        self.0.get(usize::from(uav.0)).copied().flatten()
    }

    /// Each UAV's newest telemetry, by id (`None`: never heard).
    pub fn iter(&self) -> impl Iterator<Item = Option<&Telemetry>> {
        self.0.iter().map(Option::as_ref)
    }
}
