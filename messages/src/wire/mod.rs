//! The one codec of the workspace: postcard, strict.
//!
//! postcard is positional: field order and variant order *are* the protocol.
//! So on wire types we never use `skip_serializing_if`, `flatten` or
//! `untagged`, new variants go last, and any change of layout bumps
//! [`WIRE_VERSION`] in the same commit as the golden vectors in
//! `tests/wire_format.rs`.
//!
//! The messages, one module per direction of flow (DESIGN 6):
//! [`world_to_all`], [`base_to_uav`], [`uav_to_world`], [`uav_to_base`];
//! and [`view`], the samples a live view reads.

pub mod base_to_uav;
pub mod uav_to_base;
pub mod uav_to_world;
pub mod view;
pub mod world_to_all;

use crate::error::DecodeError;
use serde::{Serialize, de::DeserializeOwned};

/// Version of the message layouts; every top-level message carries it first.
pub const WIRE_VERSION: u16 = 2;

/// A top-level message: it carries the wire version it was written with.
pub trait Versioned {
    fn wire_version(&self) -> u16;
}

/// Serializes a message. Cannot fail for the workspace's types (no maps with
/// non-string keys, no unsized sequences).
pub fn encode<T: Serialize>(msg: &T) -> Vec<u8> {
    postcard::to_allocvec(msg).expect("postcard serialization of owned data does not fail")
}

/// Reads exactly one message: trailing bytes and other wire versions are errors.
pub fn decode<T: DeserializeOwned + Versioned>(bytes: &[u8]) -> Result<T, DecodeError> {
    let (msg, rest): (T, &[u8]) =
        postcard::take_from_bytes(bytes).map_err(|e| DecodeError::Malformed(e.to_string()))?;
    if !rest.is_empty() {
        return Err(DecodeError::TrailingBytes(rest.len()));
    }
    if msg.wire_version() != WIRE_VERSION {
        return Err(DecodeError::Version {
            found: msg.wire_version(),
            expected: WIRE_VERSION,
        });
    }
    Ok(msg)
}

/// Implements [`Versioned`] for structs with a `wire_version` field.
macro_rules! versioned {
    ($($t:ty),* $(,)?) => {
        $(impl $crate::wire::Versioned for $t {
            fn wire_version(&self) -> u16 {
                self.wire_version
            }
        })*
    };
}
pub(crate) use versioned;
