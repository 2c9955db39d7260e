//! Fault schedules for `launch fleet`: what to do to which process at
//! which world tick (kill -9, restart, freeze), from the command line
//! (`--kill`, `--restart`, `--freeze`) or a file (`--faults FILE`, as
//! `launch chaos` writes them), and the injector the supervising loop asks
//! what is due.
//!
//! A schedule file (TOML):
//!
//! ```toml
//! [[fault]]
//! kind = "kill"      # kill -9 and reap
//! who = "world"      # world, base (base-0), base-K or uav:ID
//! at = 120           # when the world's progress reaches this tick
//! torn = true        # world only: then cut its log's last record in half
//!
//! [[fault]]
//! kind = "restart"   # start again, same id, flags and port
//! who = "world"
//! at = 121
//!
//! [[fault]]
//! kind = "freeze"    # SIGSTOP, then SIGCONT after ms
//! who = "uav:1"
//! at = 200
//! ms = 1500
//! ```
//!
//! The world's tick is the clock faults are timed by, and it stands still
//! while the world is down or frozen: then the next fault fires
//! [`DOWN_PAUSE`] after the one before (a world killed at 120 and restarted
//! "at 121" is restarted half a second later).

use crate::fleet::role::{Role, Size};
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::str::FromStr;
use std::time::{Duration, Instant};

/// While the world's tick stands still, the time between two faults.
pub const DOWN_PAUSE: Duration = Duration::from_millis(500);

/// The longest freeze a schedule may ask for.
pub const MAX_FREEZE_MS: u64 = 60_000;

/// Who a fault is for: a process of the fleet, spelt and read as
/// [`Role`] is (`uav-2`; the documented `uav:2` is read too).
pub type Target = Role;

/// `WHO@TICK` (`--kill`, `--restart`): a process and a world tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct At {
    pub target: Target,
    pub at: u32,
}

impl FromStr for At {
    type Err = String;

    fn from_str(s: &str) -> Result<At, String> {
        let (who, at) = s
            .split_once('@')
            .ok_or("expected WHO@TICK, e.g. uav:2@300 or world@500")?;
        Ok(At {
            target: who.parse()?,
            at: at.parse().map_err(|_| format!("'{at}' is not a tick"))?,
        })
    }
}

impl At {
    /// The fault `action` at this tick, its target checked against a fleet
    /// of `size`.
    pub fn fault(self, action: Action, size: Size) -> Result<Fault> {
        Ok(Fault {
            target: self.target.within(size)?,
            at: self.at,
            action,
        })
    }
}

/// `WHO@TICK:MS` (`--freeze`): SIGSTOP at the tick, SIGCONT `ms` later.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FreezeAt {
    pub at: At,
    pub ms: u64,
}

impl FromStr for FreezeAt {
    type Err = String;

    fn from_str(s: &str) -> Result<FreezeAt, String> {
        let (spec, ms) = s
            .rsplit_once(':')
            .filter(|(spec, _)| spec.contains('@'))
            .ok_or("expected WHO@TICK:MS, e.g. uav:1@200:1500")?;
        let ms: u64 = ms
            .parse()
            .map_err(|_| format!("'{ms}' is not a number of ms"))?;
        if !(1..=MAX_FREEZE_MS).contains(&ms) {
            return Err(format!("freeze for 1..={MAX_FREEZE_MS} ms"));
        }
        Ok(FreezeAt {
            at: spec.parse()?,
            ms,
        })
    }
}

/// What is done.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// kill -9 and reap; `torn`: the world's log then loses half its last
    /// record, as if the machine had stopped mid-write.
    Kill { torn: bool },
    /// Start again (killing it first if it runs).
    Restart,
    /// SIGSTOP, and SIGCONT `ms` later.
    Freeze { ms: u64 },
}

/// One fault of a schedule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fault {
    pub target: Target,
    pub at: u32,
    pub action: Action,
}

impl Fault {
    /// "kill world@120 torn", "freeze uav-1@200 for 1500 ms".
    pub fn describe(&self) -> String {
        let who = format!("{}@{}", self.target.name(), self.at);
        match self.action {
            Action::Kill { torn: false } => format!("kill {who}"),
            Action::Kill { torn: true } => format!("kill {who} torn"),
            Action::Restart => format!("restart {who}"),
            Action::Freeze { ms } => format!("freeze {who} for {ms} ms"),
        }
    }

    pub fn kind(&self) -> &'static str {
        match self.action {
            Action::Kill { .. } => "kill",
            Action::Restart => "restart",
            Action::Freeze { .. } => "freeze",
        }
    }
}

/// A schedule file's form (see the module doc).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduleFile {
    #[serde(default)]
    pub fault: Vec<FaultEntry>,
}

/// One `[[fault]]` of a schedule file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultEntry {
    pub kind: String,
    pub who: String,
    pub at: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ms: Option<u64>,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub torn: bool,
}

impl FaultEntry {
    pub fn of(f: &Fault) -> FaultEntry {
        let (ms, torn) = match f.action {
            Action::Kill { torn } => (None, torn),
            Action::Restart => (None, false),
            Action::Freeze { ms } => (Some(ms), false),
        };
        FaultEntry {
            kind: f.kind().to_string(),
            who: f.target.name(),
            at: f.at,
            ms,
            torn,
        }
    }

    pub fn fault(&self, size: Size) -> Result<Fault> {
        let target = Target::parse(&self.who, size)?;
        let action = match (self.kind.as_str(), self.ms) {
            ("kill", None) => Action::Kill { torn: self.torn },
            ("restart", None) => Action::Restart,
            ("freeze", Some(ms)) if (1..=MAX_FREEZE_MS).contains(&ms) => Action::Freeze { ms },
            ("freeze", Some(ms)) => bail!("freeze for {ms} ms: give 1..={MAX_FREEZE_MS}"),
            ("freeze", None) => bail!("a freeze needs ms = how long"),
            ("kill" | "restart", Some(_)) => bail!("ms is for a freeze only"),
            (k, _) => bail!("kind '{k}': expected kill, restart or freeze"),
        };
        if self.torn && !(target == Target::World && self.kind == "kill") {
            bail!("torn is for a kill of the world only");
        }
        Ok(Fault {
            target,
            at: self.at,
            action,
        })
    }
}

/// Writes a schedule file.
pub fn to_toml(faults: &[Fault]) -> String {
    let file = ScheduleFile {
        fault: faults.iter().map(FaultEntry::of).collect(),
    };
    toml::to_string(&file).expect("a schedule of plain fields serializes")
}

/// Reads a schedule file.
pub fn load(path: &Path, size: Size) -> Result<Vec<Fault>> {
    let text = messages::read_input(path).with_context(|| format!("reading {}", path.display()))?;
    parse_toml(&text, size).with_context(|| format!("in {}", path.display()))
}

pub fn parse_toml(text: &str, size: Size) -> Result<Vec<Fault>> {
    let file: ScheduleFile =
        toml::from_str(text).map_err(|e| anyhow::anyhow!(messages::toml_error(text, &e)))?;
    file.fault
        .iter()
        .enumerate()
        .map(|(i, e)| e.fault(size).with_context(|| format!("fault {}", i + 1)))
        .collect()
}

/// A fleet's faults: those of a schedule file, then of the flags.
#[derive(Debug, Clone, Copy)]
pub struct Asked<'a> {
    pub file: Option<&'a Path>,
    pub kill: &'a [At],
    pub restart: &'a [At],
    pub freeze: &'a [FreezeAt],
    /// The world keeps no log, so cannot be killed and restarted.
    pub no_world_log: bool,
}

/// The faults asked for a fleet of `size`, in firing order.
pub fn schedule(asked: Asked<'_>, size: Size) -> Result<Vec<Fault>> {
    let mut v = match asked.file {
        Some(p) => load(p, size)?,
        None => Vec::new(),
    };
    for k in asked.kill {
        v.push(k.fault(Action::Kill { torn: false }, size)?);
    }
    for r in asked.restart {
        v.push(r.fault(Action::Restart, size)?);
    }
    for f in asked.freeze {
        v.push(f.at.fault(Action::Freeze { ms: f.ms }, size)?);
    }
    if asked.no_world_log
        && v.iter()
            .any(|f| f.target == Target::World && !matches!(f.action, Action::Freeze { .. }))
    {
        bail!("the world keeps no log (--no-world-log): it cannot be killed and restarted");
    }
    sort(&mut v);
    Ok(v)
}

/// Puts faults in firing order: by tick, and at one tick a kill before a
/// freeze before a restart (so `kill X@t` and `restart X@t` is a restart).
pub fn sort(faults: &mut [Fault]) {
    faults.sort_by_key(|f| {
        let rank = match f.action {
            Action::Kill { .. } => 0,
            Action::Freeze { .. } => 1,
            Action::Restart => 2,
        };
        (f.at, rank)
    });
}

/// What the supervising loop is to do now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Due {
    Fault(Fault),
    /// SIGCONT to a frozen process.
    Thaw(Target),
}

/// Hands the faults out as the world's ticks come (see the module doc).
#[derive(Debug)]
pub struct Injector {
    faults: Vec<Fault>,
    next: usize,
    thaws: Vec<(Instant, Target)>,
    /// The world is killed (not restarted yet) or frozen.
    world_still: bool,
    last_fired: Instant,
}

impl Injector {
    pub fn new(mut faults: Vec<Fault>) -> Injector {
        sort(&mut faults);
        Injector {
            faults,
            next: 0,
            thaws: Vec::new(),
            world_still: false,
            last_fired: Instant::now(),
        }
    }

    /// Everything due at world tick `tick` or by the clock at `now`.
    pub fn due(&mut self, tick: Option<u32>, now: Instant) -> Vec<Due> {
        let mut out = Vec::new();
        self.thaws.sort_by_key(|t| t.0);
        while self.thaws.first().is_some_and(|t| t.0 <= now) {
            let (_, who) = self.thaws.remove(0);
            if who == Target::World {
                self.world_still = false;
            }
            out.push(Due::Thaw(who));
        }
        while let Some(f) = self.faults.get(self.next).copied() {
            let by_tick = tick.is_some_and(|t| f.at <= t);
            let by_pause = self.world_still && now >= self.last_fired + DOWN_PAUSE;
            if !(by_tick || by_pause) {
                break;
            }
            self.next += 1;
            self.last_fired = now;
            match f.action {
                Action::Kill { .. } if f.target == Target::World => self.world_still = true,
                Action::Restart if f.target == Target::World => self.world_still = false,
                Action::Freeze { ms } => {
                    if f.target == Target::World {
                        self.world_still = true;
                    }
                    self.thaws.push((now + Duration::from_millis(ms), f.target));
                }
                _ => {}
            }
            // While the clock stands still the next one waits a pause
            // (`last_fired` is now), unless its tick was reached already.
            out.push(Due::Fault(f));
        }
        out
    }

    /// Thaws still to come (a run must not end with a process frozen).
    pub fn pending_thaws(&self) -> Vec<Target> {
        self.thaws.iter().map(|t| t.1).collect()
    }

    /// Faults not fired yet (the tests' check that a schedule ran out).
    #[cfg(test)]
    fn left(&self) -> &[Fault] {
        &self.faults[self.next..]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_and_files_say_the_same_schedule() {
        let at = |s: &str| s.parse::<At>().unwrap();
        let flags = schedule(
            Asked {
                file: None,
                kill: &[at("world@120"), at("base@5"), at("base-1@7")],
                restart: &[at("world@121")],
                freeze: &["uav:1@200:1500".parse().unwrap()],
                no_world_log: false,
            },
            Size::new(3, 2),
        )
        .unwrap();
        let text = to_toml(&flags);
        assert_eq!(parse_toml(&text, Size::new(3, 2)).unwrap(), flags);
        assert_eq!(flags[0].describe(), "kill base-0@5");
        assert_eq!(flags[1].describe(), "kill base-1@7");
        assert_eq!(flags[4].describe(), "freeze uav-1@200 for 1500 ms");
    }

    #[test]
    fn bad_schedules_say_what_is_wrong() {
        // A schedule (after its `[[fault]]` line), and what the error says.
        let cases = [
            ("kind='kill'\nwho='uav:2'\nat=1\n", "no UAV 2"),
            ("kind='kill'\nwho='base-2'\nat=1\n", "no base replica 2"),
            ("kind='nap'\nwho='base'\nat=1\n", "kind 'nap'"),
            ("kind='freeze'\nwho='base'\nat=1\n", "needs ms"),
            ("kind='kill'\nwho='base'\nat=1\ntorn=true\n", "torn"),
            ("kind='kill'\nwho='base'\n", "at"),
            ("kind='kill'\nwho='base'\nat=1\nextra=2\n", "extra"),
        ];
        for (fault, says) in cases {
            let e = format!(
                "{:#}",
                parse_toml(&format!("[[fault]]\n{fault}"), Size::new(2, 2)).unwrap_err()
            );
            assert!(e.contains(says), "{fault:?}: {e}");
        }
    }

    #[test]
    fn bad_fault_flags_say_what_is_wrong() {
        let at = |s: &str| s.parse::<At>().unwrap_err();
        assert!(at("moon@1").contains("'moon': expected world, base, base-K, uav:ID or router-H"));
        assert!(at("uav:x@1").contains("'x' is not a UAV id"));
        assert!(at("base").contains("expected WHO@TICK"));
        assert!(at("base@soon").contains("'soon' is not a tick"));
        let freeze = |s: &str| s.parse::<FreezeAt>().unwrap_err();
        assert!(freeze("base@1").contains("WHO@TICK:MS"));
        assert!(freeze("base@1:0").contains("freeze for 1..=60000 ms"));
        assert!(freeze("base@1:long").contains("'long' is not a number of ms"));
        let too_far = "uav:3@9"
            .parse::<At>()
            .unwrap()
            .fault(Action::Restart, Size::new(3, 2));
        assert!(format!("{:#}", too_far.unwrap_err()).contains("no UAV 3 in a fleet of 3"));
        let no_log = Asked {
            file: None,
            kill: &["world@4".parse().unwrap()],
            restart: &[],
            freeze: &[],
            no_world_log: true,
        };
        assert!(
            format!("{:#}", schedule(no_log, Size::new(3, 2)).unwrap_err())
                .contains("--no-world-log")
        );
    }

    fn faults_resort(inj: &mut Injector) {
        sort(&mut inj.faults);
    }

    #[test]
    fn while_the_world_is_down_faults_come_one_pause_apart() {
        let f = |who, at, action| Fault {
            target: who,
            at,
            action,
        };
        let mut inj = Injector::new(vec![
            f(Target::World, 10, Action::Restart),
            f(Target::World, 10, Action::Kill { torn: false }),
            f(Target::Uav(0), 30, Action::Freeze { ms: 700 }),
        ]);
        let t0 = Instant::now();
        assert!(inj.due(Some(9), t0).is_empty());
        // The kill fires, and the restart of the same tick with it.
        let mut inj2 = Injector::new(inj.faults.clone());
        assert_eq!(inj2.due(Some(10), t0).len(), 2);
        // One tick later, the restart waits a pause: the tick stands still.
        inj.faults[1].at = 11;
        faults_resort(&mut inj);
        let d = inj.due(Some(10), t0);
        assert_eq!(d.len(), 1);
        assert!(matches!(
            d[0],
            Due::Fault(Fault {
                action: Action::Kill { .. },
                ..
            })
        ));
        assert!(inj.due(None, t0 + DOWN_PAUSE / 2).is_empty());
        let d = inj.due(None, t0 + DOWN_PAUSE);
        assert!(matches!(
            d[..],
            [Due::Fault(Fault {
                action: Action::Restart,
                ..
            })]
        ));
        // The world is up again: the freeze waits for its tick, then thaws.
        let t1 = t0 + DOWN_PAUSE * 4;
        assert!(inj.due(Some(29), t1).is_empty());
        assert_eq!(inj.due(Some(30), t1).len(), 1);
        assert_eq!(inj.pending_thaws(), vec![Target::Uav(0)]);
        assert!(inj.due(None, t1 + Duration::from_millis(699)).is_empty());
        assert_eq!(
            inj.due(None, t1 + Duration::from_millis(700)),
            vec![Due::Thaw(Target::Uav(0))]
        );
        assert!(inj.left().is_empty() && inj.pending_thaws().is_empty());
    }
}
