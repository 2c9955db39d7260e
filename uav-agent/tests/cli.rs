//! The binary's interface: exit codes and one-line errors (STYLE 2).

use std::path::PathBuf;
use std::process::{Command, Output};

fn uav_agent(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_uav-agent"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// A scratch folder named after the test.
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("uav-agent-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn one_line_error(out: &Output) -> String {
    assert_eq!(
        out.status.code(),
        Some(2),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.starts_with("uav-agent: "), "{err}");
    err
}

#[test]
fn an_unknown_scenario_is_one_line_and_exit_2() {
    let err = one_line_error(&uav_agent(&[
        "synthesize",
        "--scenario",
        "S9",
        "--family",
        "whole",
    ]));
    assert!(err.contains("unknown scenario 'S9'"), "{err}");
}

#[test]
fn a_wrong_flag_value_is_one_line_and_exit_2() {
    let err = one_line_error(&uav_agent(&["synthesize", "--family", "most"]));
    assert!(err.contains("most"), "{err}");
    one_line_error(&uav_agent(&["synthesize", "--no-such-flag"]));
    // Out of range, or a file that could not be written: refused before
    // any synthesis, not taken as something else.
    let err = one_line_error(&uav_agent(&["synthesize", "--threads", "0"]));
    assert!(err.contains("0 is not in 1..=256"), "{err}");
    let err = one_line_error(&uav_agent(&["synthesize", "--bench", "0"]));
    assert!(err.contains("0 is not in 1..=1000"), "{err}");
    let err = one_line_error(&uav_agent(&[
        "synthesize",
        "--out",
        "/no-such-folder/c.bin",
    ]));
    assert!(err.contains("no folder /no-such-folder"), "{err}");
}

#[test]
fn synthesize_prints_the_table_and_writes_a_loadable_artifact() {
    let d = scratch("artifact");
    let ctl = d.join("s1.ctl");
    let report = d.join("s1.json");
    let out = uav_agent(&[
        "synthesize",
        "--scenario",
        "S1",
        "--family",
        "whole",
        "--out",
        ctl.to_str().unwrap(),
        "--report",
        report.to_str().unwrap(),
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("whole          86          82             4"),
        "{text}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(json["games"].as_array().map(Vec::len), Some(86));
    let out = uav_agent(&["check", "--artifact", ctl.to_str().unwrap()]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("verified 82/82 goals"));
    // The artifact holds no receding-horizon controllers.
    let err = one_line_error(&uav_agent(&[
        "check",
        "--artifact",
        ctl.to_str().unwrap(),
        "--controller",
        "rh",
    ]));
    assert!(err.contains("no receding-horizon controllers"), "{err}");
    // Damaged: one byte flipped near the end.
    let mut bytes = std::fs::read(&ctl).unwrap();
    let n = bytes.len();
    bytes[n - 3] ^= 0x10;
    let bad = d.join("bad.ctl");
    std::fs::write(&bad, bytes).unwrap();
    let err = one_line_error(&uav_agent(&["check", "--artifact", bad.to_str().unwrap()]));
    assert!(err.contains("damaged"), "{err}");
    // Another map.
    let scen = d.join("ring.toml");
    std::fs::write(
        &scen,
        "name = \"ring\"\nmap = \"\"\"\n#####\n#...#\nB...#\n#...#\n#####\n\"\"\"\nfires = [ { cell = [2, 2], intensity = \"L\" } ]\n[params]\nmin_fuel = 10\n",
    )
    .unwrap();
    let err = one_line_error(&uav_agent(&[
        "check",
        "--artifact",
        ctl.to_str().unwrap(),
        "--scenario",
        scen.to_str().unwrap(),
    ]));
    assert!(err.contains("made for another map"), "{err}");
    // Not a file at all.
    let err = one_line_error(&uav_agent(&[
        "check",
        "--artifact",
        d.join("none.ctl").to_str().unwrap(),
    ]));
    assert!(err.contains("none.ctl"), "{err}");
    std::fs::remove_dir_all(&d).unwrap();
}
