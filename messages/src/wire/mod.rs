//! The codec of the fleet's messages: postcard, strict. (Other bytes in the
//! workspace, the world's durable log and the agents' goal tables, are
//! postcard too but are files of one process, not messages between them.)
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
///
/// The version is read first, on its own: a message of another version may
/// have another layout, which must read as a version mismatch, not as
/// malformed bytes.
pub fn decode<T: DeserializeOwned + Versioned>(bytes: &[u8]) -> Result<T, DecodeError> {
    let malformed = |e: postcard::Error| DecodeError::Malformed(e.to_string());
    let (found, _): (u16, &[u8]) = postcard::take_from_bytes(bytes).map_err(malformed)?;
    check_version(found)?;
    let (msg, rest): (T, &[u8]) = postcard::take_from_bytes(bytes).map_err(malformed)?;
    if !rest.is_empty() {
        return Err(DecodeError::TrailingBytes(rest.len()));
    }
    // Equal to `found` for every message that carries its version first;
    // checked again so that one which did not could not slip through.
    check_version(msg.wire_version())?;
    Ok(msg)
}

fn check_version(found: u16) -> Result<(), DecodeError> {
    if found == WIRE_VERSION {
        Ok(())
    } else {
        Err(DecodeError::Version {
            found,
            expected: WIRE_VERSION,
        })
    }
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
