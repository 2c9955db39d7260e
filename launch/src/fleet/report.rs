//! What a fleet run gives ([`FleetReport`]) or why it gave nothing
//! ([`FleetError`]), and how both are printed.

use crate::fleet::args::FleetArgs;
use crate::mission::radio_summary;
use anyhow::Result;
use fire_world::node::FleetResult;
use serde::Serialize;
use std::time::Duration;

/// Milliseconds, to a tenth.
pub fn ms(d: Duration) -> f64 {
    (d.as_secs_f64() * 1e4).round() / 10.0
}

/// What a fleet run gives: the world's result and what launch measured.
#[derive(Debug, Clone, Serialize)]
pub struct FleetReport {
    #[serde(flatten)]
    pub result: FleetResult,
    pub scenario: String,
    pub uavs: u16,
    /// Base replicas started.
    pub bases: u8,
    pub mode: String,
    pub seed: u64,
    #[serde(flatten)]
    pub faults: FaultLog,
    /// Malformed samples the base and the UAVs dropped (the world's are
    /// in `malformed`).
    pub malformed_base: u64,
    pub malformed_uavs: u64,
    /// Largest peak resident memory of a UAV agent process, in kB (0 if unknown).
    pub peak_rss_kb_agent: u64,
    /// Messages the processes' Zenoh access control refused, summed over
    /// the processes that exited (one killed with -9 writes no count).
    pub denied: u64,
    /// Wall-clock seconds of the run, start-up included.
    pub wall_s: f64,
    /// The network it ran on and how the processes link: "loopback, 1
    /// router", "netns loss 5% rate 1mbit, peer to peer".
    pub net: String,
    /// Moves the UAVs decided without their tick's orders (a base gone or
    /// silent past `GOAL_WAIT`), and with a radio, telemetry the base gave
    /// up waiting for: waits that ran out. While both are 0 and no process
    /// was lost, a lockstep run is the simulator's run.
    pub moves_without_orders: u64,
    pub telemetry_given_up: u64,
    /// Per world restart: ms from starting the new world process to its
    /// first frame (log read, replayed, peers back).
    pub world_restart_ms: Vec<f64>,
    /// The emulated radio's counts per link (docs/radio.md), when there was one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub radio: Option<messages::radio::RadioReport>,
    /// "mtls+acl" (every link mutual TLS, Zenoh access control in every
    /// process) or "none" (`--insecure`).
    pub security: String,
    /// Seconds from the first process started to the world's start (every
    /// process up and linked to those it talks to: the handshakes included).
    pub startup_s: f64,
    /// Who allocated: ticks the drones allocated for themselves (no base
    /// heard) and each hand-over.
    pub allocation: crate::sim::AllocationReport,
    /// Samples and payload bytes each kind of process put and heard.
    pub traffic: Traffic,
    /// What `--mcap` / `--foxglove` recorded, when asked.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recorded: Option<Recorded>,
}

/// A fleet's recording: the states the observer heard and passed on.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Recorded {
    pub states: u32,
    /// Ticks between the first and the last state never heard (the
    /// observer fell behind and the fleet dropped its samples).
    pub missed: u32,
    /// The MCAP file, when there is one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mcap: Option<std::path::PathBuf>,
}

/// Samples and payload bytes put and heard, per kind of process (summed
/// over its processes that exited).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Traffic {
    pub world: fleet_runtime::shell::Traffic,
    pub bases: fleet_runtime::shell::Traffic,
    pub uavs: fleet_runtime::shell::Traffic,
}

/// The faults a run saw, as launch timed them.
#[derive(Debug, Clone, Default, Serialize)]
pub struct FaultLog {
    /// Faults injected: "kill uav:2@300 (at tick 301)".
    pub injected: Vec<String>,
    /// Per UAV kill: ms from kill -9 to the world's "lost", and to the
    /// base's first allocation without it.
    pub detect_ms: Vec<f64>,
    pub realloc_ms: Vec<f64>,
    /// Per kill of the replica the drones followed: ms from kill -9 to the
    /// first tick a drone acted on the next one's orders (another
    /// replica's, or the drones' own).
    pub failover_ms: Vec<f64>,
    /// UAV tokens that came back during the run, and base tokens lost.
    pub rejoined: u32,
    pub base_lost: u32,
}

/// Why a fleet did not give a result.
#[derive(Debug, thiserror::Error)]
pub enum FleetError {
    /// Bad flags, missing binaries, a fleet that did not come up: exit 2.
    #[error("{0:#}")]
    Start(anyhow::Error),
    /// ctrl-c or SIGTERM.
    #[error("interrupted")]
    Interrupted,
    /// The run went on past `--timeout-s`, or the world died.
    #[error("{0}")]
    Run(String),
}

pub fn print_report(a: &FleetArgs, rep: &FleetReport) -> Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let o = &rep.result.outcome;
    if a.json {
        writeln!(out, "{}", serde_json::to_string(rep)?)?;
        return Ok(());
    }
    writeln!(
        out,
        "{}; {} UAV(s) lost, {} refused moves",
        o.human_line(&rep.scenario, rep.uavs, &rep.mode, rep.seed),
        rep.result.uavs_lost,
        o.faults
    )?;
    if let Some(r) = &rep.radio {
        writeln!(out, "{}", radio_summary(r))?;
    }
    if rep.bases > 1 {
        writeln!(
            out,
            "{} base replicas ({})",
            rep.bases,
            crate::keys::span("base", rep.bases.into())
        )?;
    }
    if let Some(line) = rep.allocation.summary() {
        writeln!(out, "{line}")?;
    }
    if rep.denied > 0 {
        writeln!(
            out,
            "access control: {} messages denied (each process's log names the subjects)",
            rep.denied
        )?;
    }
    let per_tick = |bytes: u64| bytes as f64 / f64::from(rep.result.outcome.ticks.max(1));
    if a.bench {
        writeln!(
            out,
            "bench: {:.0} ticks/s, tick latency p50 {} us p99 {} us, peak memory per agent {:.1} MB, kill to lost {:?} ms, kill to re-allocation {:?} ms, base kill to the next allocator {:?} ms, bytes heard per tick {:.0} (world {:.0}, bases {:.0}, UAVs {:.0}), wall {:.1} s",
            rep.result.ticks_per_s,
            rep.result.tick_latency_p50_us,
            rep.result.tick_latency_p99_us,
            rep.peak_rss_kb_agent as f64 / 1024.0,
            rep.faults.detect_ms,
            rep.faults.realloc_ms,
            rep.faults.failover_ms,
            per_tick(
                rep.traffic.world.received_bytes
                    + rep.traffic.bases.received_bytes
                    + rep.traffic.uavs.received_bytes
            ),
            per_tick(rep.traffic.world.received_bytes),
            per_tick(rep.traffic.bases.received_bytes),
            per_tick(rep.traffic.uavs.received_bytes),
            rep.wall_s
        )?;
    }
    Ok(())
}
