//! The `launch` binary end to end: sim, replay, figures, bad input.

use std::path::PathBuf;
use std::process::Command;

/// `launch`, with its controller cache in a folder of the target dir (never
/// the user's ~/.cache).
fn launch() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_launch"));
    c.env("XDG_CACHE_HOME", test_cache_home());
    c
}

fn test_cache_home() -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("xdg-cache")
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("launch-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn sim_prints_one_json_object_with_the_report_keys() {
    let out = launch()
        .args([
            "sim",
            "--scenario",
            "S2",
            "--uavs",
            "3",
            "--seed",
            "7",
            "--json",
        ])
        .output()
        .unwrap();
    // Every key of the simulator's outcome, read back through its type.
    let o: fire_world::Outcome = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(out.status.code(), Some(if o.success { 0 } else { 1 }));
    assert_eq!(o.time_s, 3 * u64::from(o.ticks));
}

#[test]
fn replay_accepts_a_trace_and_detects_one_edited_by_hand() {
    let d = temp_dir("replay");
    let trace = d.join("t.jsonl");
    let st = launch()
        .args([
            "sim",
            "--scenario",
            "S3",
            "--uavs",
            "2",
            "--seed",
            "5",
            "--trace",
        ])
        .arg(&trace)
        .status()
        .unwrap();
    assert!(st.code() == Some(0) || st.code() == Some(1));
    let ok = launch().arg("replay").arg(&trace).output().unwrap();
    assert_eq!(
        ok.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&ok.stdout)
    );
    // Move UAV 1 one cell east at some tick in the middle.
    let text = std::fs::read_to_string(&trace).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let k = lines
        .iter()
        .position(|l| l.starts_with("{\"t\":200,\"uav\":1,"))
        .expect("tick 200 is in the trace");
    let edited_line = lines[k].replacen("\"x\":", "\"x\":1", 1);
    lines[k] = edited_line;
    std::fs::write(&trace, lines.join("\n") + "\n").unwrap();
    let bad = launch().arg("replay").arg(&trace).output().unwrap();
    assert_eq!(bad.status.code(), Some(1));
    let msg = String::from_utf8_lossy(&bad.stdout);
    assert!(
        msg.contains(&format!(":{}: the replay differs", k + 1)),
        "{msg}"
    );
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn figures_are_written() {
    let d = temp_dir("figures");
    let a = d.join("mission.png");
    let st = launch()
        .args(["sim", "--scenario", "S1", "--uavs", "3", "--figure"])
        .arg(&a)
        .status()
        .unwrap();
    assert!(st.code() == Some(0) || st.code() == Some(1));
    let b = d.join("scenarios.png");
    assert!(
        launch()
            .args(["scenarios", "--figure"])
            .arg(&b)
            .status()
            .unwrap()
            .success()
    );
    let c = d.join("table.png");
    let st = launch()
        .args([
            "table2",
            "--runs",
            "2",
            "--scenarios",
            "S2",
            "--max-uavs",
            "4",
            "--plot",
        ])
        .arg(&c)
        .status()
        .unwrap();
    assert!(st.success());
    for p in [a, b, c] {
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{}", p.display());
        assert!(bytes.len() > 10_000, "{} is a real picture", p.display());
    }
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn bad_input_is_a_clear_error_with_exit_code_two() {
    let cases: [&[&str]; 5] = [
        &["sim", "--scenario", "S9"],
        &["sim", "--uavs", "many"],
        &["sim", "--p-fail", "2"],
        &["sim", "--bogus"],
        &["table2", "--modes", "sideways"],
    ];
    for args in cases {
        let out = launch().args(args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(!err.trim().is_empty(), "{args:?}");
    }
    let d = temp_dir("bad");
    let f = d.join("bad.toml");
    std::fs::write(
        &f,
        "fires = [\n  { cell = [3, 6], intensity = \"H\" },\n]\n",
    )
    .unwrap();
    let out = launch()
        .args(["sim", "--scenario"])
        .arg(&f)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml:2: fire at (3,6) is on an obstacle"),
        "{err}"
    );
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn a_generated_scenario_is_written_and_every_command_takes_it() {
    let d = temp_dir("generate");
    let f = d.join("g.toml");
    let out = launch()
        .args(["scenarios", "--generate", "--size", "10", "--fires", "3"])
        .args(["--seed", "5", "--out"])
        .arg(&f)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let text = std::fs::read_to_string(&f).unwrap();
    assert!(text.starts_with("name = \"gen-10-3-5\""), "{text}");
    // The same seed to standard output gives the same file.
    let again = launch()
        .args(["scenarios", "--generate", "--size", "10", "--fires", "3"])
        .args(["--seed", "5"])
        .output()
        .unwrap();
    assert_eq!(String::from_utf8(again.stdout).unwrap(), text);

    let sim = launch()
        .args(["sim", "--uavs", "2", "--seed", "1", "--json", "--scenario"])
        .arg(&f)
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&sim.stdout).unwrap();
    assert!(v["ticks"].as_u64().unwrap() > 0, "{v}");

    let csv = d.join("t.csv");
    let t2 = launch()
        .args([
            "table2",
            "--runs",
            "2",
            "--max-uavs",
            "3",
            "--modes",
            "sync",
        ])
        .arg("--scenario")
        .arg(&f)
        .arg("--csv")
        .arg(&csv)
        .output()
        .unwrap();
    assert_eq!(t2.status.code(), Some(0), "{t2:?}");
    let table = std::fs::read_to_string(&csv).unwrap();
    assert!(table.contains("gen-10-3-5"), "{table}");
}

#[test]
fn a_bad_generate_request_is_one_line_and_exit_two() {
    let out = launch()
        .args(["scenarios", "--generate", "--size", "80", "--fires", "3"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(
        err.trim(),
        "launch: --size 80 is out of range: a generated map is 8 to 64 cells wide"
    );
    let out = launch()
        .args(["scenarios", "--size", "20"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}
