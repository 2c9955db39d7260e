//! The `base-station` binary end to end: what a user types and sees.

use std::process::{Command, Output};

fn base_station(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_base-station"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8(b.to_vec()).expect("utf-8 output")
}

#[test]
fn allocate_json_shows_clusters_and_assignment_for_the_fires_of_s1() {
    let out = base_station(&[
        "allocate",
        "--fires",
        "2,7,H;6,6,M;5,2,M",
        "--uavs",
        "0,4;1,5",
        "--mode",
        "sync",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("valid JSON");
    // Priorities 3, 2, 2 (the tie by centroid x: (5,2) before (6,6)); two
    // UAVs for three clusters: one each to the first two.
    let clusters = v["clusters"].as_array().unwrap();
    let summary: Vec<(u64, u64, f64)> = clusters
        .iter()
        .map(|c| {
            (
                c["priority"].as_u64().unwrap(),
                c["share"].as_u64().unwrap(),
                c["centroid"]["x"].as_f64().unwrap(),
            )
        })
        .collect();
    assert_eq!(summary, vec![(3, 1, 2.0), (2, 1, 5.0), (2, 0, 6.0)]);
    assert_eq!(clusters[0]["members"][0]["intensity"], "High");
    assert_eq!(clusters[0]["uavs"], serde_json::json!([1]));
    let a = v["assignments"].as_array().unwrap();
    assert_eq!(a[0]["goal"], serde_json::json!({"x": 5, "y": 2}));
    assert_eq!(a[1]["goal"], serde_json::json!({"x": 2, "y": 7}));
    assert_eq!(a[1]["drop_water"], true);
    assert_eq!(v["mode"], "sync");
    assert_eq!(v["base"], serde_json::json!({"x": 0, "y": 4}));
    assert!(v["elbow"].is_null());
}

#[test]
fn allocate_prints_a_readable_table_without_json() {
    let out = base_station(&[
        "allocate",
        "--fires",
        "1,1,H;2,1,M;7,7,M;8,7,L",
        "--uavs",
        "0,4;1,5;8,5",
        "--mode",
        "nonsync",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let s = text(&out.stdout);
    assert!(s.contains("clusters: elbow at k = 2"), "{s}");
    assert!(s.contains("(1.5,1)"), "{s}");
    // UAV 1 in NonSync takes the fire its leader left: (2,1), g = -10/40.
    let line = s
        .lines()
        .find(|l| l.trim_start().starts_with("1  (1,5)"))
        .expect("a row for UAV 1");
    assert!(line.contains("of (2,1) -0.25"), "{line}");
}

#[test]
fn bad_input_is_one_line_on_stderr_and_exit_two() {
    for args in [
        &["allocate", "--fires", "2,7;6,6,M", "--uavs", "0,4"][..],
        &["allocate", "--fires", "20,7,H", "--uavs", "0,4"],
        &["allocate", "--fires", "3,6,H", "--uavs", "0,4"],
        &[
            "allocate", "--fires", "2,7,H", "--uavs", "0,4", "--mode", "chaos",
        ],
        &["allocate", "--fires", "2,7,H", "--uavs", "3,6"],
        &["allocate", "--fires", "2,7,H", "--uavs", "0,4,x"],
        &[
            "allocate",
            "--fires",
            "2,7,H",
            "--uavs",
            "0,4",
            "--frobnicate",
        ],
        &["allocate", "--fires", "2,7,H"],
        &["explode"],
    ] {
        let out = base_station(args);
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(out.stdout.is_empty(), "{args:?}");
    }
    let err = text(&base_station(&["allocate", "--fires", "3,6,H", "--uavs", "0,4"]).stderr);
    assert_eq!(err, "base-station: fire at (3,6) is on an obstacle\n");
}

#[test]
fn help_documents_the_uav_spec() {
    let out = base_station(&["allocate", "--help"]);
    assert_eq!(out.status.code(), Some(0));
    let s = text(&out.stdout);
    assert!(
        s.contains("x,y,gx,gy") && s.contains("entered") && s.contains("landed"),
        "{s}"
    );
}
