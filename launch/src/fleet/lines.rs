//! The JSON lines the fleet's processes write on stdout, read through the
//! very types their writers serialize: [`WorldLine`], [`BaseLine`],
//! [`UavLine`], and the [`ExitLine`] every process ends with. Which types
//! a line may be is known from who wrote it, never guessed from its text.

use crate::fleet::role::Role;
use base_station::node::BaseLine;
use fire_world::node::WorldLine;
use fleet_runtime::shell::ExitLine;
use serde::Deserialize;
use serde::de::DeserializeOwned;
use uav_agent::node::{FailoverLine, UavLine};

/// One line of one process.
#[derive(Debug, Clone, PartialEq)]
pub enum Line {
    World(WorldLine),
    Base(BaseLine),
    Uav(UavLine),
    /// A drone says who allocates from which tick.
    Failover(FailoverLine),
    Exit(ExitLine),
}

/// A UAV's own lines (each with its `kind` tag).
#[derive(Deserialize)]
#[serde(untagged)]
enum UavOwn {
    Done(UavLine),
    Failover(FailoverLine),
}

/// What a process of one kind writes: its own lines, then its exit line
/// (each type carries its own `kind` tag, so at most one matches).
#[derive(Deserialize)]
#[serde(untagged)]
enum Written<T> {
    Exit(ExitLine),
    Own(T),
}

impl Line {
    /// The line `text` of the process `role`; `None` if it is not one of
    /// that process's lines.
    pub fn parse(role: Role, text: &str) -> Option<Line> {
        fn read<T: DeserializeOwned>(text: &str, own: fn(T) -> Line) -> Option<Line> {
            match serde_json::from_str::<Written<T>>(text).ok()? {
                Written::Exit(e) => Some(Line::Exit(e)),
                Written::Own(t) => Some(own(t)),
            }
        }
        match role {
            Role::World => read(text, Line::World),
            Role::Base(_) => read(text, Line::Base),
            // A router writes its exit line only.
            Role::Router(_) => serde_json::from_str(text).ok().map(Line::Exit),
            Role::Uav(_) => read(text, |l| match l {
                UavOwn::Done(d) => Line::Uav(d),
                UavOwn::Failover(f) => Line::Failover(f),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fire_world::node::FleetResult;

    fn exit() -> ExitLine {
        ExitLine {
            role: "uav".into(),
            peak_rss_kb: 5120,
            denied: 2,
            malformed: 0,
            malformed_from: Vec::new(),
            traffic: fleet_runtime::shell::Traffic {
                sent: 3,
                sent_bytes: 120,
                received: 9,
                received_bytes: 900,
            },
        }
    }

    #[test]
    fn the_exit_line_reads_as_it_is_written() {
        assert_eq!(
            serde_json::to_string(&exit()).unwrap(),
            r#"{"kind":"exit","role":"uav","peak_rss_kb":5120,"denied":2,"malformed":0,"malformed_from":[],"traffic":{"sent":3,"sent_bytes":120,"received":9,"received_bytes":900}}"#
        );
    }

    #[test]
    fn each_process_line_reads_back_as_what_was_written() {
        let result = WorldLine::Result(Box::new(FleetResult {
            outcome: fire_world::Outcome {
                success: true,
                ticks: 40,
                time_s: 120,
                fuel: 300,
                drops: 5,
                extinguished: 4,
                burnt_out: 1,
                max_burning: 6,
                engine_failures: 2,
                faults: 2,
            },
            uavs_lost: 1,
            online: 3,
            moves: fire_world::log::MoveCounts {
                faults_per_uav: vec![0, 2],
                missed_per_uav: vec![1, 0],
                malformed: 3,
                duplicates: 4,
            },
            stopped: false,
            ticks_per_s: 812.5,
            tick_latency_p50_us: 900,
            tick_latency_p99_us: 2100,
            world_restarts: 1,
        }));
        let base = BaseLine::Done {
            tick: 9,
            allocations: 10,
            malformed: 1,
            radio_up: None,
            missing: 2,
            world_lost: 0,
            world_wait_ms: 7,
        };
        let uav = UavLine {
            uav: 1,
            stats: uav_agent::node::UavStats {
                moves: 30,
                without_orders: 2,
                ..Default::default()
            },
            radio: None,
        };
        let cases = [
            (
                Role::World,
                serde_json::to_string(&result),
                Line::World(result.clone()),
            ),
            (
                Role::Base(0),
                serde_json::to_string(&base),
                Line::Base(base.clone()),
            ),
            (Role::Uav(1), serde_json::to_string(&uav), Line::Uav(uav)),
            (
                Role::Base(0),
                serde_json::to_string(&exit()),
                Line::Exit(exit()),
            ),
        ];
        for (role, text, want) in cases {
            let text = text.unwrap();
            assert_eq!(Line::parse(role, &text), Some(want), "{text}");
        }
    }

    #[test]
    fn a_line_of_another_process_or_no_json_is_none() {
        // Both the world and the base have a `resumed` line, of other fields.
        let base = serde_json::to_string(&BaseLine::Resumed {
            tick: 3,
            from_telemetry: 2,
        })
        .unwrap();
        assert!(Line::parse(Role::World, &base).is_none());
        assert!(matches!(
            Line::parse(Role::Base(0), &base),
            Some(Line::Base(BaseLine::Resumed { tick: 3, .. }))
        ));
        assert!(Line::parse(Role::Uav(0), "synthesizing...").is_none());
        assert!(Line::parse(Role::World, r#"{"kind":"exit"}"#).is_none());
    }
}
