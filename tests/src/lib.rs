//! Integration and fault-injection tests of the fleet.
//!
//! Skeleton: the logic lands with its issue.
