//! The base station: K-means clustering, apportionment and cost-based allocation of DESIGN 5 and 8, as pure functions.
//!
//! Skeleton: the logic lands with its issue.
