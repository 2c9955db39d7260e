//! The sim and replay player: one timeline for every browser, played,
//! paused, stepped, scrubbed and sped up from the page (`POST /control`).
//! One task owns it; requests come in on a bounded queue.

use super::server::{Control, ControlReply};
use super::state::{Envelope, EventView, Frame, MapView, PlayerView};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{mpsc, watch};

/// States per second when the page opens.
const START_SPEED: f64 = 10.0;
/// Bounds of the speed (states per second).
const MIN_SPEED: f64 = 0.25;
const MAX_SPEED: f64 = 500.0;
/// Requests waiting for the player; more are refused (503), never queued
/// without bound.
pub(super) const QUEUE: usize = 16;

/// Where the player is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Player {
    index: usize,
    len: usize,
    playing: bool,
    speed: f64,
}

impl Player {
    pub(super) fn new(len: usize) -> Player {
        Player {
            index: 0,
            len,
            playing: len > 1,
            speed: START_SPEED,
        }
    }

    fn view(&self) -> PlayerView {
        PlayerView {
            playing: self.playing,
            speed: self.speed,
            index: self.index,
            len: self.len,
        }
    }

    fn last(&self) -> usize {
        self.len.saturating_sub(1)
    }

    /// Applies one request.
    pub(super) fn apply(&mut self, c: Control) {
        match c {
            Control::Play => {
                if self.index >= self.last() {
                    self.index = 0;
                }
                self.playing = self.len > 1;
            }
            Control::Pause => self.playing = false,
            Control::Step(d) => {
                self.playing = false;
                let i = self.index as i64 + d;
                self.index = i.clamp(0, self.last() as i64) as usize;
            }
            Control::Seek(t) => {
                self.playing = false;
                self.index = (t as usize).min(self.last());
            }
            Control::Speed(s) => self.speed = s.clamp(MIN_SPEED, MAX_SPEED),
        }
    }

    /// One state on while playing; stops at the end.
    fn advance(&mut self) {
        if self.playing && self.index < self.last() {
            self.index += 1;
        }
        if self.index >= self.last() {
            self.playing = false;
        }
    }
}

/// The run's events (in tick order) up to the state shown.
fn shown<'e>(events: &'e [EventView], frame: &Frame) -> &'e [EventView] {
    &events[..events.partition_point(|e| e.tick <= frame.tick)]
}

/// The JSON clients get for the player at `p`: its state and the events
/// up to it.
pub(super) fn json(map: &MapView, frames: &[Frame], events: &[EventView], p: &Player) -> Arc<str> {
    let frame = &frames[p.index];
    Envelope {
        map,
        frame,
        player: Some(p.view()),
        events: shown(events, frame),
    }
    .to_json()
    .into()
}

/// Runs the player until its queue closes, publishing every state it shows.
pub(super) async fn run(
    map: Arc<MapView>,
    frames: Arc<Vec<Frame>>,
    events: Arc<Vec<EventView>>,
    tx: watch::Sender<Arc<str>>,
    mut requests: mpsc::Receiver<(Control, ControlReply)>,
) {
    let mut p = Player::new(frames.len());
    loop {
        tx.send_replace(json(&map, &frames, &events, &p));
        let wait = Duration::from_secs_f64(1.0 / p.speed);
        tokio::select! {
            r = requests.recv() => match r {
                Some((c, reply)) => {
                    p.apply(c);
                    // The state is published before the answer, so a
                    // client that reads /state after its click sees it.
                    tx.send_replace(json(&map, &frames, &events, &p));
                    let _ = reply.send(p.view());
                }
                None => break,
            },
            () = tokio::time::sleep(wait), if p.playing => p.advance(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_player_steps_scrubs_and_stops_at_the_end() {
        let mut p = Player::new(5);
        assert!(p.playing);
        p.apply(Control::Pause);
        p.apply(Control::Step(1));
        p.apply(Control::Step(1));
        assert_eq!((p.index, p.playing), (2, false));
        p.apply(Control::Step(-1));
        assert_eq!(p.index, 1);
        p.apply(Control::Step(-5));
        assert_eq!(p.index, 0);
        p.apply(Control::Seek(99));
        assert_eq!(p.index, 4);
        p.apply(Control::Step(1));
        assert_eq!(p.index, 4);
        // Play from the end starts over.
        p.apply(Control::Play);
        assert_eq!((p.index, p.playing), (0, true));
        for _ in 0..10 {
            p.advance();
        }
        assert_eq!((p.index, p.playing), (4, false));
        p.apply(Control::Speed(1e9));
        assert_eq!(p.speed, MAX_SPEED);
        p.apply(Control::Speed(0.0001));
        assert_eq!(p.speed, MIN_SPEED);
        assert!(!Player::new(1).playing);
    }
}
