//! The view's HTTP server on loopback: the page, `GET /state` (the latest
//! state as JSON), `GET /events` (Server-Sent Events, one per state) and,
//! for sim and replay, `POST /control` (the player).
//!
//! The producer (the player, or the fleet's subscriber) writes the latest
//! state's JSON into a `watch` channel and never waits for a client: each
//! client's stream reads the newest value when it can, so a slow browser
//! skips states and a closed tab only drops its stream.

use super::state::PlayerView;
use anyhow::{Context, Result, bail};
use axum::Router;
use axum::extract::{Query, State};
use axum::http::{StatusCode, header};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use serde::Deserialize;
use std::convert::Infallible;
use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::sync::Arc;
use tokio::sync::{Semaphore, mpsc, oneshot, watch};
use tokio_stream::StreamExt as _;
use tokio_stream::wrappers::WatchStream;

/// The page: plain JavaScript drawing on a canvas, no build step.
const PAGE: &str = include_str!("page.html");

/// Browsers (event streams) served at once; one more is told 503. Each
/// holds a socket and a task, nothing that the mission waits on.
const MAX_STREAMS: usize = 32;

/// The address `--view` binds when given no value: loopback, a free port.
pub const DEFAULT_ADDR: &str = "127.0.0.1:0";

/// A listening socket, bound before the mission starts so that a bad or
/// busy address is a start-up error.
#[derive(Debug)]
pub struct Bound {
    listener: std::net::TcpListener,
    addr: SocketAddr,
    opened: watch::Sender<u32>,
}

impl Bound {
    /// The page's address.
    pub fn url(&self) -> String {
        format!("http://{}/", self.addr)
    }

    /// The number of event streams (browsers showing the page) opened so
    /// far, closed ones included.
    pub fn browsers(&self) -> watch::Receiver<u32> {
        self.opened.subscribe()
    }
}

/// Parses `flag`'s ADDR (`--view`, `--foxglove`): `PORT`, `HOST:PORT` or
/// `[V6]:PORT`, with a loopback host (127.0.0.0/8, ::1 or `localhost`).
pub(crate) fn parse_addr(flag: &str, s: &str) -> Result<SocketAddr> {
    let s = s.trim();
    if let Ok(port) = s.parse::<u16>() {
        return Ok(SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), port));
    }
    let a: SocketAddr = match s.strip_prefix("localhost:") {
        Some(port) => {
            let port = port
                .parse::<u16>()
                .with_context(|| format!("{flag} {s}: '{port}' is not a port"))?;
            SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), port)
        }
        None => s.parse().with_context(|| {
            format!("{flag} {s}: expected PORT or 127.0.0.1:PORT (a loopback address)")
        })?,
    };
    if !a.ip().is_loopback() {
        bail!(
            "{flag} {s}: {} is not a loopback address; it is served on 127.0.0.1 only",
            a.ip()
        );
    }
    Ok(a)
}

/// Binds `--view`'s address and says where the page is (stderr).
pub fn bind(addr: &str) -> Result<Bound> {
    let a = parse_addr("--view", addr)?;
    let listener = std::net::TcpListener::bind(a).map_err(|e| {
        if e.kind() == std::io::ErrorKind::AddrInUse {
            anyhow::anyhow!("--view {a}: the port is in use (pick another, or 0 for a free one)")
        } else {
            anyhow::anyhow!("--view {a}: cannot listen: {e}")
        }
    })?;
    listener
        .set_nonblocking(true)
        .context("setting the view's socket non-blocking")?;
    let addr = listener
        .local_addr()
        .context("reading the view's address")?;
    let b = Bound {
        listener,
        addr,
        opened: watch::Sender::new(0),
    };
    eprintln!("launch: live view at {}", b.url());
    Ok(b)
}

/// A request to the sim and replay player.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Control {
    Play,
    Pause,
    /// Pause, then one state forward (or back with -1).
    Step(i64),
    /// Pause at this state.
    Seek(u32),
    /// States per second while playing.
    Speed(f64),
}

/// `POST /control?action=...`: play, pause, step, back, seek&tick=N, speed&value=S.
#[derive(Debug, Deserialize)]
struct ControlQuery {
    action: String,
    tick: Option<u32>,
    value: Option<f64>,
}

impl ControlQuery {
    fn control(&self) -> Result<Control, String> {
        Ok(match self.action.as_str() {
            "play" => Control::Play,
            "pause" => Control::Pause,
            "step" => Control::Step(1),
            "back" => Control::Step(-1),
            "seek" => Control::Seek(self.tick.ok_or("seek needs tick=N")?),
            "speed" => match self.value {
                Some(v) if v.is_finite() && v > 0.0 => Control::Speed(v),
                _ => {
                    return Err(
                        "speed needs value=S, a positive number of states per second".into(),
                    );
                }
            },
            other => {
                return Err(format!(
                    "unknown action '{other}': use play, pause, step, back, seek or speed"
                ));
            }
        })
    }
}

/// The player's answer: its state after the request.
pub(super) type ControlReply = oneshot::Sender<PlayerView>;

#[derive(Debug, Clone)]
struct App {
    latest: watch::Receiver<Arc<str>>,
    control: Option<mpsc::Sender<(Control, ControlReply)>>,
    streams: Arc<Semaphore>,
    opened: Arc<watch::Sender<u32>>,
}

fn router(app: App) -> Router {
    Router::new()
        .route("/", get(|| async { Html(PAGE) }))
        .route("/state", get(state))
        .route("/events", get(events))
        .route("/control", post(control))
        .with_state(app)
}

async fn state(State(app): State<App>) -> Response {
    let body = app.latest.borrow().clone();
    (
        [
            (header::CONTENT_TYPE, "application/json"),
            (header::CACHE_CONTROL, "no-store"),
        ],
        body.to_string(),
    )
        .into_response()
}

async fn events(State(app): State<App>) -> Response {
    let Ok(permit) = Arc::clone(&app.streams).try_acquire_owned() else {
        return (
            StatusCode::SERVICE_UNAVAILABLE,
            format!("at most {MAX_STREAMS} live views at once"),
        )
            .into_response();
    };
    app.opened.send_modify(|n| *n += 1);
    let stream = WatchStream::new(app.latest.clone()).map(move |json| {
        // The permit lives as long as the stream: a closed tab frees it.
        let _held = &permit;
        Ok::<_, Infallible>(Event::default().data(&*json))
    });
    Sse::new(stream)
        .keep_alive(KeepAlive::default())
        .into_response()
}

async fn control(
    State(app): State<App>,
    q: Result<Query<ControlQuery>, axum::extract::rejection::QueryRejection>,
) -> Response {
    let Some(tx) = app.control else {
        return (
            StatusCode::CONFLICT,
            "a fleet is live: it has no player to control",
        )
            .into_response();
    };
    let q = match q {
        Ok(Query(q)) => q,
        Err(e) => {
            return (
                StatusCode::BAD_REQUEST,
                format!("{e}: expected ?action=play|pause|step|back|seek&tick=N|speed&value=S"),
            )
                .into_response();
        }
    };
    let c = match q.control() {
        Ok(c) => c,
        Err(e) => return (StatusCode::BAD_REQUEST, e).into_response(),
    };
    let (reply, answer) = oneshot::channel();
    // A full queue means the player is behind: say so rather than wait.
    if tx.try_send((c, reply)).is_err() {
        return (StatusCode::SERVICE_UNAVAILABLE, "the player is busy").into_response();
    }
    match answer.await {
        Ok(p) => axum::Json(p).into_response(),
        Err(_) => (StatusCode::SERVICE_UNAVAILABLE, "the player has stopped").into_response(),
    }
}

/// Serves until `shutdown` fires. `control` is the player's queue (none
/// for the fleet).
pub(super) async fn serve(
    bound: Bound,
    latest: watch::Receiver<Arc<str>>,
    control: Option<mpsc::Sender<(Control, ControlReply)>>,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> Result<()> {
    let listener = tokio::net::TcpListener::from_std(bound.listener).context("serving the view")?;
    let app = App {
        latest,
        control,
        streams: Arc::new(Semaphore::new(MAX_STREAMS)),
        opened: Arc::new(bound.opened),
    };
    axum::serve(listener, router(app))
        .with_graceful_shutdown(shutdown)
        .await
        .context("serving the view")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_loopback_addresses_are_taken() {
        assert_eq!(
            parse_addr("--view", "8080").unwrap().to_string(),
            "127.0.0.1:8080"
        );
        assert_eq!(parse_addr("--view", "127.0.0.1:0").unwrap().port(), 0);
        assert_eq!(
            parse_addr("--view", "localhost:9").unwrap().to_string(),
            "127.0.0.1:9"
        );
        assert!(parse_addr("--view", "[::1]:80").unwrap().ip().is_loopback());
        let e = format!("{:#}", parse_addr("--view", "0.0.0.0:80").unwrap_err());
        assert!(e.contains("not a loopback address"), "{e}");
        assert!(parse_addr("--view", "192.168.1.2:80").is_err());
        let e = format!("{:#}", parse_addr("--view", "here").unwrap_err());
        assert!(e.contains("expected PORT"), "{e}");
    }

    #[test]
    fn a_port_in_use_is_a_clear_error() {
        let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let port = taken.local_addr().unwrap().port();
        let e = format!("{:#}", bind(&port.to_string()).unwrap_err());
        assert!(e.contains("the port is in use"), "{e}");
        let b = bind("127.0.0.1:0").unwrap();
        assert_ne!(b.addr.port(), 0);
        assert!(b.url().starts_with("http://127.0.0.1:"));
    }

    #[test]
    fn control_requests_are_read_or_refused_with_a_reason() {
        let q = |action: &str, tick, value| ControlQuery {
            action: action.into(),
            tick,
            value,
        };
        assert_eq!(q("step", None, None).control(), Ok(Control::Step(1)));
        assert_eq!(q("back", None, None).control(), Ok(Control::Step(-1)));
        assert_eq!(q("seek", Some(4), None).control(), Ok(Control::Seek(4)));
        assert!(q("seek", None, None).control().is_err());
        assert_eq!(
            q("speed", None, Some(20.0)).control(),
            Ok(Control::Speed(20.0))
        );
        assert!(q("speed", None, Some(-1.0)).control().is_err());
        assert!(q("speed", None, Some(f64::NAN)).control().is_err());
        assert!(
            q("jump", None, None)
                .control()
                .unwrap_err()
                .contains("unknown action")
        );
    }
}
