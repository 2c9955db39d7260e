//! The wildfire and the world step of DESIGN 2, 3 and 8: a pure, deterministic state machine.
//!
//! Skeleton: the logic lands with its issue.
