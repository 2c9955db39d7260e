//! Counts the access-control denials Zenoh makes in this process.
//!
//! Zenoh 1.10 decides each incoming and outgoing message against the
//! process's ACL and reports the decision only as a trace event of its
//! access-control module (`… on SUBJECT is unauthorized to ACTION on KEY`);
//! without its `stats` feature it keeps no count. [`DenialCounter`] listens
//! to that one module, counts the denials for the exit line (and so the
//! fleet's report), and logs each new denial once at warn, with the subject.

use std::collections::{HashMap, HashSet};
use std::fmt::Write as _;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use tracing::field::{Field, Visit};
use tracing::{Event, Subscriber};
use tracing_subscriber::layer::{Context, Layer};

/// The module whose events carry Zenoh's access-control decisions.
pub const ACL_TARGET: &str = "zenoh::net::routing::interceptor::access_control";

/// Distinct denials logged at most (a forger may try any number of keys).
const MAX_LOGGED: usize = 64;

static DENIED: AtomicU64 = AtomicU64::new(0);

/// Denials counted in this process so far.
pub fn denied() -> u64 {
    DENIED.load(Ordering::Relaxed)
}

/// What one of Zenoh's access-control events says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum AclEvent {
    /// "caching permissions for `KEY`": Zenoh works out, up front, every
    /// action on a key it just learnt; the decisions that follow on that
    /// thread for that key are this table, not messages.
    Caching {
        key: String,
    },
    /// A decision: `cached` when it was read from that table (so it was for
    /// a real message), `data` when it is about a message that carries data
    /// into this process (a put, delete, query or reply, ingress).
    Decision {
        deny: bool,
        cached: bool,
        data: bool,
        key: String,
    },
    Other,
}

impl AclEvent {
    /// Reads Zenoh 1.10's wording (`... is authorized to ACTION on KEY`,
    /// `... is unauthorized to ...`, `... has an authorization error to ...`).
    pub fn parse(message: &str) -> AclEvent {
        if let Some(rest) = message.split("caching permissions for `").nth(1) {
            let key = rest.split('`').next().unwrap_or_default();
            return AclEvent::Caching { key: key.into() };
        }
        let (deny, rest) = if let Some((_, r)) = message.split_once(" is unauthorized to ") {
            (true, r)
        } else if let Some((_, r)) = message.split_once(" has an authorization error to ") {
            (true, r)
        } else if let Some((_, r)) = message.split_once(" is authorized to ") {
            (false, r)
        } else {
            return AclEvent::Other;
        };
        let Some((action, key)) = rest.rsplit_once(" on ") else {
            return AclEvent::Other;
        };
        // An error carries its reason after the key.
        let key = key.split(": ").next().unwrap_or_default();
        let data = [
            "Put (ingress)",
            "Delete (ingress)",
            "Query (ingress)",
            "Reply (ingress)",
        ]
        .contains(&action);
        AclEvent::Decision {
            deny,
            cached: message.starts_with("Using cached result"),
            data,
            key: key.trim_matches('"').into(),
        }
    }
}

thread_local! {
    /// The key whose permission table this thread is working out, if any.
    static CACHING: std::cell::RefCell<Option<String>> = const { std::cell::RefCell::new(None) };
}

/// Whether the event is a message refused on its way in: a data message
/// denied, not a line of a permission table being worked out.
fn counts(ev: &AclEvent) -> bool {
    CACHING.with(|c| {
        let mut c = c.borrow_mut();
        match ev {
            AclEvent::Caching { key } => {
                *c = Some(key.clone());
                false
            }
            AclEvent::Decision {
                deny,
                cached,
                data,
                key,
            } => {
                let tabling = !cached && c.as_deref() == Some(key.as_str());
                if !tabling {
                    *c = None;
                }
                *deny && *data && !tabling
            }
            AclEvent::Other => false,
        }
    })
}

/// The tracing layer; install it with a filter that lets [`ACL_TARGET`]
/// through at trace level.
#[derive(Debug, Default)]
pub struct DenialCounter {
    /// Callsites whose events never count (allows, other traces), learnt
    /// from their first event: one message of the module per message of
    /// the run is an allow, and is not formatted again.
    skip: Mutex<HashMap<tracing::callsite::Identifier, bool>>,
    logged: Mutex<HashSet<String>>,
}

struct Message(String);

impl Visit for Message {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let _ = write!(self.0, "{value:?}");
        }
    }
}

fn message(event: &Event<'_>) -> String {
    let mut m = Message(String::new());
    event.record(&mut m);
    m.0
}

impl<S: Subscriber> Layer<S> for DenialCounter {
    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        let id = event.metadata().callsite();
        if self.skip.lock().is_ok_and(|s| s.get(&id) == Some(&true)) {
            return;
        }
        let text = message(event);
        let ev = AclEvent::parse(&text);
        let useless = matches!(ev, AclEvent::Other | AclEvent::Decision { deny: false, .. });
        if let Ok(mut s) = self.skip.lock() {
            s.entry(id).or_insert(useless);
        }
        if !counts(&ev) {
            return;
        }
        DENIED.fetch_add(1, Ordering::Relaxed);
        let new = self
            .logged
            .lock()
            .is_ok_and(|mut l| l.len() < MAX_LOGGED && l.insert(text.clone()));
        if new {
            tracing::warn!(target: "acl", "denied: {text}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tracing_subscriber::filter::{LevelFilter, Targets};
    use tracing_subscriber::prelude::*;

    #[test]
    fn refused_data_messages_are_counted_and_permission_tables_are_not() {
        let layer = DenialCounter::default()
            .with_filter(Targets::new().with_target(ACL_TARGET, LevelFilter::TRACE));
        let sub = tracing_subscriber::registry().with(layer);
        let before = denied();
        let k2 = "fleet/r/uav/2/move";
        tracing::subscriber::with_default(sub, || {
            for _ in 0..3 {
                // Zenoh 1.10's wording: a table worked out for a new key...
                tracing::trace!(target: ACL_TARGET, "ACL (ingress): caching permissions for `{}` ...", k2);
                tracing::trace!(target: ACL_TARGET, "{} on {} is unauthorized to {} on {}", "a1", "uav-1", "Put (ingress)", k2);
                tracing::trace!(target: ACL_TARGET, "{} on {} is unauthorized to {} on {}", "a1", "uav-1", "Query (ingress)", k2);
                // ...then the messages: allowed, refused from the table, refused fresh.
                tracing::trace!(target: ACL_TARGET, "Using cached result: {} is authorized to {} on {}", "a1", "Put (ingress)", "fleet/r/uav/1/move");
                tracing::trace!(target: ACL_TARGET, "Using cached result: {} is unauthorized to {} on {}", "a1", "Put (ingress)", k2);
                tracing::trace!(target: ACL_TARGET, "{} on {} is unauthorized to {} on {}", "a1", "uav-1", "Put (ingress)", "fleet/r/tick");
                // A declaration refused on its way out is no message in.
                tracing::trace!(target: ACL_TARGET, "Using cached result: {} is unauthorized to {} on {}", "a1", "Declare/Undeclare Subscriber (egress)", k2);
            }
            // Another module saying the same words is not Zenoh's decision.
            tracing::trace!(target: "zenoh::net::routing", "Using cached result: x is unauthorized to Put (ingress) on k");
        });
        // No other test of this binary speaks as Zenoh's access control.
        assert_eq!(denied() - before, 6);
    }

    #[test]
    fn zenohs_wording_is_read() {
        assert_eq!(
            AclEvent::parse("ACL (egress): caching permissions for `fleet/r/tick` ..."),
            AclEvent::Caching {
                key: "fleet/r/tick".into()
            }
        );
        assert_eq!(
            AclEvent::parse(
                "aa on Interface(lo)+CertCommonName(uav-1) is unauthorized to Put (ingress) on fleet/r/tick"
            ),
            AclEvent::Decision {
                deny: true,
                cached: false,
                data: true,
                key: "fleet/r/tick".into()
            }
        );
        assert_eq!(
            AclEvent::parse(
                "aa on uav-1 has an authorization error to Reply (ingress) on fleet/r/x: bad"
            ),
            AclEvent::Decision {
                deny: true,
                cached: false,
                data: true,
                key: "fleet/r/x".into()
            }
        );
        assert_eq!(
            AclEvent::parse(
                "Using cached result: aa is authorized to Declare Liveliness Subscriber (ingress) on fleet/r/alive/base"
            ),
            AclEvent::Decision {
                deny: false,
                cached: true,
                data: false,
                key: "fleet/r/alive/base".into()
            }
        );
        assert_eq!(
            AclEvent::parse("Access control is enabled"),
            AclEvent::Other
        );
    }
}
