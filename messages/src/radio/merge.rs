//! The radio counts of a fleet run, merged from what its processes
//! reported: the base's uplinks and each drone's downlink (the simulator
//! merges its cores' counts the same way).

use super::stats::{DroneLinkReport, LinkReport, LinkStats, RadioReport};
use crate::model::types::UavId;

/// One report per link, in id order. Each drone's last report counts; a
/// drone that reported nothing (killed, say) counts zeros.
pub fn merge_radio(
    uavs: u16,
    stale_after: u32,
    up: Option<&[LinkStats]>,
    downs: &[(u16, DroneLinkReport)],
) -> RadioReport {
    RadioReport {
        links: UavId::fleet(uavs)
            .map(|UavId(i)| {
                let d = downs
                    .iter()
                    .rev()
                    .find(|(u, _)| *u == i)
                    .map(|(_, d)| *d)
                    .unwrap_or_default();
                LinkReport {
                    uav: i,
                    down: d.down,
                    up: up
                        .and_then(|u| u.get(usize::from(i)).copied())
                        .unwrap_or_default(),
                    stale_ticks: d.stale_ticks,
                }
            })
            .collect(),
        stale_after,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merged_counts_take_each_drones_last_report_and_zeros_for_the_silent() {
        let d = |sent| DroneLinkReport {
            down: LinkStats {
                sent,
                ..LinkStats::default()
            },
            stale_ticks: 1,
        };
        let up = vec![
            LinkStats {
                sent: 7,
                ..LinkStats::default()
            };
            3
        ];
        let r = merge_radio(3, 5, Some(&up), &[(0, d(1)), (2, d(2)), (0, d(4))]);
        assert_eq!(r.links[0].down.sent, 4);
        assert_eq!(r.links[1].down, LinkStats::default());
        assert_eq!(r.links[2].up.sent, 7);
        assert_eq!(r.stale_after, 5);
    }
}
