//! The live view (`--view [ADDR]`): a page on 127.0.0.1 that shows a
//! mission as it goes, for `launch sim`, `launch replay` and `launch fleet`.
//!
//! Layout:
//! - `state`: the page's format, what is shown as JSON (the page's and
//!   `/state`'s): the map once, then one frame per state of the world.
//! - `server`: the HTTP server (axum) on loopback: the page (`page.html`),
//!   `/state`, `/events` (Server-Sent Events), `/control`.
//! - The sources of the states:
//!   - `timeline` (sim and replay): the whole mission is run first, one
//!     frame per state read off the in-process world; `player` plays them
//!     (pause, step, speed, scrub).
//!   - `live` (the fleet): a subscriber-only Zenoh observer that keeps the
//!     latest state and never slows the lockstep; `tracker`: that state,
//!     the world's own view of itself with the orders and links drawn.
//!
//! The surface is the few items below: [`bind`] the address before the
//! mission starts, then either [`run_timeline`] and [`serve_timeline`], or
//! [`start_live`] and [`LiveView::watch`] once the fleet is up. A
//! recorder (`crate::recording`) takes the same states through
//! [`StateSink`], built from [`ClusterView`] and [`UavView`].

mod live;
mod player;
mod server;
mod state;
mod timeline;
mod tracker;

pub use live::{
    LiveConfig, LiveView, Sink, StateSink, Written, publish_every, start as start_live,
};
pub(crate) use server::parse_addr;
pub use server::{Bound, DEFAULT_ADDR, bind};
pub use state::{ClusterView, EventView, Frame, MapView, UavView};
pub use timeline::{events as timeline_events, run as run_timeline};

use anyhow::{Context, Result};
use std::sync::Arc;
use tokio::sync::{mpsc, watch};

/// Serves the frames of an in-process mission, and its events (in tick
/// order), until ctrl-c or SIGTERM.
pub fn serve_timeline(
    bound: Bound,
    map: MapView,
    frames: Vec<Frame>,
    events: Vec<EventView>,
) -> Result<()> {
    anyhow::ensure!(!frames.is_empty(), "the mission has no state to show");
    crate::synthesis::handle_signals_here();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .context("starting the view's runtime")?;
    let url = bound.url();
    rt.block_on(async move {
        let map = Arc::new(map);
        let frames = Arc::new(frames);
        let events = Arc::new(events);
        let first = player::json(&map, &frames, &events, &player::Player::new(frames.len()));
        let (tx, rx) = watch::channel(first);
        // Bounded: a request beyond it is refused with 503 (server.rs).
        let (ctl, requests) = mpsc::channel(player::QUEUE);
        let playing = tokio::spawn(player::run(map, frames, events, tx, requests));
        eprintln!("launch: serving the mission at {url}; ctrl-c to stop");
        // Stopping the player drops the channel's sender, which ends every
        // event stream: the server's graceful stop then has nothing open.
        let abort = playing.abort_handle();
        let shutdown = async move {
            stop_signal().await;
            abort.abort();
        };
        server::serve(bound, rx, Some(ctl), shutdown).await
    })
}

/// ctrl-c or SIGTERM.
async fn stop_signal() {
    use tokio::signal::unix::{SignalKind, signal};
    match signal(SignalKind::terminate()) {
        Ok(mut term) => {
            tokio::select! {
                _ = tokio::signal::ctrl_c() => {}
                _ = term.recv() => {}
            }
        }
        Err(_) => {
            let _ = tokio::signal::ctrl_c().await;
        }
    }
}
