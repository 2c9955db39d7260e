//! The UAV controller runtime and the GR(1) synthesizer of DESIGN 4, with an independent verifier.
//!
//! Skeleton: the logic lands with its issue.
