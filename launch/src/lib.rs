//! Runs missions in-process, spawns the local fleet, and runs the experiments of DESIGN 7.
//!
//! Skeleton: the logic lands with its issue.
