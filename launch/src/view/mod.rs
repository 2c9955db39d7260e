//! The live view (`--view [ADDR]`): a page on 127.0.0.1 that shows a
//! mission as it goes, for `launch sim`, `launch replay` and `launch fleet`.
//!
//! - [`state`]: what is shown, as JSON (the page's and `/state`'s format).
//! - [`server`]: the HTTP server (axum): the page, `/state`, `/events`
//!   (Server-Sent Events), `/control`.
//! - [`timeline`] and [`player`]: sim and replay run the whole mission
//!   first and play its states (pause, step, speed, scrub).
//! - [`live`]: the fleet's view, a subscriber-only Zenoh peer that keeps
//!   the latest state and never slows the lockstep; [`tracker`]: that
//!   state, rebuilt from the samples it reads.

pub mod live;
pub mod player;
pub mod server;
pub mod state;
pub mod timeline;
pub mod tracker;

use anyhow::{Context, Result};
use server::Bound;
use state::{Frame, MapView};
use std::sync::Arc;
use tokio::sync::{mpsc, watch};

/// Serves the frames of an in-process mission until ctrl-c or SIGTERM.
pub fn serve_timeline(bound: Bound, map: MapView, frames: Vec<Frame>) -> Result<()> {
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
        let first = player::json(&map, &frames, &player::Player::new(frames.len()));
        let (tx, rx) = watch::channel(first);
        // Bounded: a request beyond it is refused with 503 (server.rs).
        let (ctl, requests) = mpsc::channel(player::QUEUE);
        let playing = tokio::spawn(player::run(map, frames, tx, requests));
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
