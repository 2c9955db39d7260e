//! Sharing the available UAVs out among clusters (DESIGN 5 step 2, 8).
//!
//! How it works: with fewer UAVs than clusters, the first clusters in
//! priority order get one each. Otherwise Hamilton's method: each cluster
//! gets `floor(n rho_c / rho_tot)`, the UAVs left over go one by one to the
//! largest remainders `n rho_c mod rho_tot` (exact integers; ties to the
//! higher priority), and then each cluster still at 0, in priority order,
//! takes one from the cluster of largest share at that moment (ties: the
//! lower-priority one).
//!
//! ```
//! use base_station::share::apportion;
//! // 3 UAVs over priorities 5 and 3: 15/8 = 1 r 7 and 9/8 = 1 r 1; the one
//! // left goes to remainder 7.
//! assert_eq!(apportion(&[5, 3], 3), vec![2, 1]);
//! // Fewer UAVs than clusters: one each, in priority order.
//! assert_eq!(apportion(&[5, 3, 3], 2), vec![1, 1, 0]);
//! ```

/// The share of each cluster, `priorities` in priority order (index 0 is
/// the highest); the shares add up to `n`.
pub fn apportion(priorities: &[u32], n: u32) -> Vec<u32> {
    let mut out = Vec::with_capacity(priorities.len());
    apportion_into(priorities, n, &mut out);
    out
}

/// [`apportion`] into a reused buffer.
pub(crate) fn apportion_into(priorities: &[u32], n: u32, out: &mut Vec<u32>) {
    out.clear();
    let m = priorities.len();
    if (n as usize) < m {
        out.extend((0..m).map(|i| u32::from(i < n as usize)));
        return;
    }
    let total: u64 = priorities.iter().map(|&p| u64::from(p)).sum();
    if total == 0 {
        // Not reachable from clusters (every fire is worth 1 to 3), but a
        // share must still add up: all of it to the first cluster, then the
        // zero rule below hands one to each other cluster.
        out.extend((0..m).map(|i| if i == 0 { n } else { 0 }));
    } else {
        let scaled = |i: usize| u64::from(n) * u64::from(priorities[i]);
        out.extend((0..m).map(|i| (scaled(i) / total) as u32));
        let left = u64::from(n) - out.iter().map(|&s| u64::from(s)).sum::<u64>();
        // Cluster i gets one of the `left` UAVs when fewer than `left`
        // clusters come before it in (remainder desc, priority order).
        let rem = |i: usize| scaled(i) % total;
        for (i, share) in out.iter_mut().enumerate() {
            let ahead = (0..m)
                .filter(|&j| rem(j) > rem(i) || (rem(j) == rem(i) && j < i))
                .count() as u64;
            if ahead < left {
                *share += 1;
            }
        }
    }
    for i in 0..m {
        if out[i] == 0 {
            // n >= m and a cluster holds 0, so the largest share is >= 2.
            let donor = (0..m)
                .max_by_key(|&j| (out[j], j))
                .expect("there is at least this cluster");
            out[donor] -= 1;
            out[i] = 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn remainders_go_to_the_largest_fraction_and_a_zero_takes_from_the_largest() {
        // n = 5, rho = 9, 3, 1, 1, rho_tot = 14. n rho = 45, 15, 5, 5:
        // floors 3, 1, 0, 0 (sum 4), remainders 3, 1, 5, 5. One UAV left: the
        // remainders 5 tie, it goes to the higher priority (index 2):
        // 3, 1, 1, 0. Index 3 holds 0: the donor is the largest share,
        // index 0 (3): 2, 1, 1, 1.
        assert_eq!(apportion(&[9, 3, 1, 1], 5), vec![2, 1, 1, 1]);
    }

    #[test]
    fn donor_ties_go_to_the_lower_priority_and_the_donor_is_recomputed() {
        // n = 4, rho = 6, 6, 1, 1, tot 14. n rho = 24, 24, 4, 4: floors
        // 1, 1, 0, 0, remainders 10, 10, 4, 4. Two left: indices 0 and 1:
        // 2, 2, 0, 0. Index 2 at 0: largest share 2 at indices 0 and 1, the
        // lower priority gives: 2, 1, 1, 0. Index 3 at 0: now only index 0
        // has 2: 1, 1, 1, 1.
        assert_eq!(apportion(&[6, 6, 1, 1], 4), vec![1, 1, 1, 1]);
        // n = 5 with the same: 30, 30, 5, 5 -> floors 2, 2, 0, 0, remainders
        // 2, 2, 5, 5: the one left goes to index 2: 2, 2, 1, 0. Index 3
        // takes from index 1 (ties to the lower priority): 2, 1, 1, 1.
        assert_eq!(apportion(&[6, 6, 1, 1], 5), vec![2, 1, 1, 1]);
    }

    #[test]
    fn fewer_uavs_than_clusters_go_one_each_in_priority_order() {
        assert_eq!(apportion(&[3, 2, 2], 2), vec![1, 1, 0]);
        assert_eq!(apportion(&[3, 2, 2], 0), vec![0, 0, 0]);
        assert_eq!(apportion(&[], 4), Vec::<u32>::new());
    }

    #[test]
    fn exact_quotas_need_no_remainder() {
        // 6 UAVs, 4 : 2 -> 4, 2 exactly.
        assert_eq!(apportion(&[4, 2], 6), vec![4, 2]);
    }

    #[test]
    fn shares_always_add_up_and_leave_no_cluster_empty() {
        for m in 1..=8usize {
            for n in m as u32..=12 {
                for seed in 0..20u32 {
                    let p: Vec<u32> = (0..m as u32)
                        .map(|i| 1 + (i * 7 + seed * 13) % 17)
                        .collect();
                    let s = apportion(&p, n);
                    assert_eq!(s.iter().sum::<u32>(), n, "{p:?} {n}");
                    assert!(s.iter().all(|&x| x >= 1), "{p:?} {n} {s:?}");
                }
            }
        }
    }
}
