//! The UAV process's flags, shared by `uav-agent run` (with Zenoh's flags
//! beside them) and by `launch`, which builds them with no `net` feature.

use crate::controllers::ControllerKind;
use crate::error::Result;

/// The UAV process's flags (without Zenoh's, so that `launch` can build
/// them with no `net` feature). [`RunArgs::to_args`] gives them back.
#[derive(Debug, Clone, PartialEq, Eq, clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub process: fleet_runtime::process::ProcessArgs,
    /// This UAV's id (0-based, below `--uavs`).
    #[arg(long)]
    pub id: u16,
    /// The controller family.
    #[arg(long, value_enum, default_value_t = ControllerKind::Whole)]
    pub controller: ControllerKind,
    /// How the base gives a cluster's UAVs fires: what the drones do when
    /// they allocate for themselves (no base heard).
    #[arg(long, value_enum, default_value_t = base_station::Mode::Sync)]
    pub mode: base_station::Mode,
    /// Load the controllers from this artifact (`synthesize --out`)
    /// instead of synthesizing them at start-up.
    #[arg(long, value_name = "FILE")]
    pub controllers: Option<std::path::PathBuf>,
}

impl RunArgs {
    /// The flags as command-line arguments (after `run`).
    pub fn to_args(&self) -> Vec<String> {
        use fleet_runtime::process::{push_flag, push_pairs};
        let mut v = self.process.to_args();
        push_pairs(
            &mut v,
            [
                ("--id", self.id.to_string()),
                ("--controller", self.controller.flag()),
                ("--mode", self.mode.name().to_string()),
            ],
        );
        let controllers = self.controllers.as_ref().map(|p| p.display());
        push_flag(&mut v, "--controllers", controllers);
        v
    }

    /// The node, with its controllers loaded or synthesized.
    pub fn node(&self) -> Result<crate::node::UavNode, String> {
        let p = &self.process;
        if self.id >= p.uavs {
            return Err(format!("--id {} is not below --uavs {}", self.id, p.uavs));
        }
        let kind = self.controller;
        let s = p.scenario()?;
        // An agent holds only the goals it gets: read one at a time from the
        // artifact, or synthesized one at a time when there is none.
        let ctrl = match &self.controllers {
            Some(p) => crate::artifact::open_lazy(p, &s.map, kind).map_err(|e| e.to_string())?,
            None => crate::controllers::lazy_synthesized(&s.map, kind),
        };
        let mut cfg = crate::node::UavConfig::new(messages::UavId(self.id), p.uavs);
        cfg.radio = p.link_model(s.map.base())?;
        cfg.allocator = Some(crate::node::Allocator {
            map: s.map.clone(),
            mode: self.mode,
        });
        Ok(crate::node::UavNode::new(cfg, crate::Agent::new(ctrl)))
    }
}
