//! The `launch` binary end to end: sim, replay, figures, bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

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

/// A fresh temporary folder, removed when its test passes (kept, to be
/// looked at, when it fails).
struct TempDir(PathBuf);

impl TempDir {
    fn join(&self, file: &str) -> PathBuf {
        self.0.join(file)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

fn temp_dir(name: &str) -> TempDir {
    let d = std::env::temp_dir().join(format!("launch-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    TempDir(d)
}

/// Runs `launch ARGS` to its end, its output captured.
fn run(args: &[&str]) -> Output {
    launch().args(args).output().unwrap()
}

/// Runs `launch table2 --runs 2 EXTRA`: a small table, quick to make.
fn table2(extra: &[&str]) -> Output {
    run(&[&["table2", "--runs", "2"][..], extra].concat())
}

/// Runs a mission (`launch ARGS`) that must end with the mission's own
/// exit code: 0 (success) or 1 (failed).
fn mission(args: &[&str]) {
    let out = run(args);
    assert!(
        matches!(out.status.code(), Some(0 | 1)),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Runs `launch ARGS`, which must be refused with exit code 2; its stderr.
fn refused(args: &[&str]) -> String {
    let out = run(args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    err
}

fn path(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 temporary path")
}

#[test]
fn sim_prints_one_json_object_with_the_report_keys() {
    let out = run(&[
        "sim",
        "--scenario",
        "S2",
        "--uavs",
        "3",
        "--seed",
        "7",
        "--json",
    ]);
    // Every key of the simulator's outcome, read back through its type.
    let o: fire_world::Outcome = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(out.status.code(), Some(if o.success { 0 } else { 1 }));
    assert_eq!(o.time_s, 3 * u64::from(o.ticks));
}

#[test]
fn replay_accepts_a_trace_and_detects_one_edited_by_hand() {
    let d = temp_dir("replay");
    let trace = d.join("t.jsonl");
    let t = path(&trace);
    mission(&[
        "sim",
        "--scenario",
        "S3",
        "--uavs",
        "2",
        "--seed",
        "5",
        "--trace",
        t,
    ]);
    let ok = run(&["replay", t]);
    assert_eq!(
        ok.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&ok.stdout)
    );
    // Blank lines left at the end are no difference.
    let whole = std::fs::read_to_string(&trace).unwrap();
    std::fs::write(&trace, whole + "\n\n").unwrap();
    assert_eq!(run(&["replay", t]).status.code(), Some(0));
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
    let bad = run(&["replay", t]);
    assert_eq!(bad.status.code(), Some(1));
    let msg = String::from_utf8_lossy(&bad.stdout);
    assert!(
        msg.contains(&format!(":{}: the replay differs", k + 1)),
        "{msg}"
    );
    // A header value no run could have written is a damaged header (exit
    // 2, one line), not a difference found by replaying.
    let header: serde_json::Value = serde_json::from_str(&lines[0]).unwrap();
    for (key, value, why) in [
        (
            "p_fail",
            serde_json::json!(5.0),
            "--p-fail 5 is not a probability",
        ),
        ("uavs", serde_json::json!(0), "0 UAVs (1 to "),
        (
            "max_ticks",
            serde_json::json!(0),
            "--max-ticks must be at least 1",
        ),
    ] {
        let mut h = header.clone();
        h[key] = value;
        lines[0] = h.to_string();
        std::fs::write(&trace, lines.join("\n") + "\n").unwrap();
        let err = refused(&["replay", t]);
        assert!(
            err.contains("a header no run writes") && err.contains(why),
            "{err}"
        );
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
}

#[test]
fn a_trace_of_a_scenario_file_replays_with_that_file_and_no_other() {
    let d = temp_dir("replay_file");
    let trace = d.join("t.jsonl");
    let t = path(&trace);
    // S3's map and fires under a name of its own.
    let s3 = messages::model::scenario::BUILTIN[2].1;
    let file = d.join("mine.toml");
    std::fs::write(&file, s3.replacen("name = \"S3\"", "name = \"MINE\"", 1)).unwrap();
    let map = path(&file);
    mission(&[
        "sim",
        "--scenario",
        map,
        "--uavs",
        "2",
        "--seed",
        "5",
        "--trace",
        t,
    ]);
    let ok = run(&["replay", t, "--scenario", map]);
    let said = String::from_utf8_lossy(&ok.stdout);
    assert!(ok.status.success() && said.contains("identical"), "{said}");
    // Without the file, or with another map's: a clear refusal, exit 2.
    let e = refused(&["replay", t]);
    assert!(
        e.contains("'MINE', which is not built in: give its file with --scenario"),
        "{e}"
    );
    let other = d.join("other.toml");
    std::fs::write(
        &other,
        std::fs::read_to_string(map)
            .unwrap()
            .replacen("name = \"MINE\"", "name = \"OTHER\"", 1),
    )
    .unwrap();
    let e = refused(&["replay", t, "--scenario", path(&other)]);
    assert!(e.contains("is 'OTHER'"), "{e}");
}

#[test]
fn figures_are_written() {
    let d = temp_dir("figures");
    let a = d.join("mission.png");
    mission(&[
        "sim",
        "--scenario",
        "S1",
        "--uavs",
        "3",
        "--figure",
        path(&a),
    ]);
    let b = d.join("scenarios.png");
    assert!(run(&["scenarios", "--figure", path(&b)]).status.success());
    let c = d.join("table.png");
    let st = table2(&["--scenarios", "S2", "--max-uavs", "4", "--plot", path(&c)]).status;
    assert!(st.success());
    for p in [a, b, c] {
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{}", p.display());
        assert!(bytes.len() > 10_000, "{} is a real picture", p.display());
    }
}

#[test]
fn bad_input_is_a_clear_error_with_exit_code_two() {
    let cases: [&[&str]; 9] = [
        &["table2", "--scenarios", "S1,S1"],
        &["scenarios", "--generate", "--size", "10", "--fires", "0"],
        &["sim", "--scenario", "S9"],
        &["sim", "--uavs", "many"],
        &["sim", "--p-fail", "2"],
        &["sim", "--bogus"],
        &["table2", "--modes", "sideways"],
        &["chaos", "--timeout-s", "0"],
        &["chaos", "--out", "Cargo.toml"],
    ];
    for args in cases {
        let err = refused(args);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(!err.trim().is_empty(), "{args:?}");
    }
    // An output a command could not write is refused when read, before
    // the table is run or the picture drawn.
    let err = refused(&["table2", "--csv", "/no-such-folder/t.csv"]);
    assert!(err.contains("no folder /no-such-folder"), "{err}");
    let err = refused(&["sim", "--figure", "mission.txt"]);
    assert!(err.contains("a picture is one of .png"), "{err}");
    let err = refused(&["sim", "--uavs", "3", "--radio-outage", "5-10:9"]);
    assert!(err.contains("an outage of UAV 9, in a fleet of 3"), "{err}");
    // A negative number is read as the flag's value, and refused as one.
    let err = refused(&["sim", "--seed", "-1"]);
    assert!(
        err.contains("invalid value '-1' for '--seed <SEED>'"),
        "{err}"
    );
    let err = refused(&["sim", "--p-fail", "-0.1"]);
    assert!(err.contains("--p-fail -0.1 is not a probability"), "{err}");
    // A run of no tick is refused, not reported as a failure.
    let err = refused(&["sim", "--max-ticks", "0"]);
    assert!(err.contains("--max-ticks must be at least 1"), "{err}");
    let d = temp_dir("bad");
    let f = d.join("bad.toml");
    std::fs::write(
        &f,
        "fires = [\n  { cell = [3, 6], intensity = \"H\" },\n]\n",
    )
    .unwrap();
    let err = refused(&["sim", "--scenario", path(&f)]);
    assert!(
        err.contains("bad.toml:2: fire at (3,6) is on an obstacle"),
        "{err}"
    );
}

#[test]
fn an_input_file_past_the_cap_is_refused_before_it_is_read_whole() {
    // A wrong path (a device, a disk image) is refused in one line, not
    // read into memory: a sparse file one byte past the cap stands for it.
    let d = temp_dir("huge");
    let f = d.join("huge.toml");
    std::fs::File::create(&f)
        .unwrap()
        .set_len(messages::MAX_INPUT_BYTES + 1)
        .unwrap();
    let f = path(&f);
    for args in [
        &["sim", "--scenario", f][..],
        &["sim", "--radio", f],
        &["fleet", "--faults", f],
        &["host", "--plan", f, "--host", "ground"],
    ] {
        let err = refused(args);
        assert!(err.contains("larger than 16 MiB"), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
    }
}

#[test]
fn a_generated_scenario_is_written_and_every_command_takes_it() {
    let d = temp_dir("generate");
    let f = d.join("g.toml");
    let generate = ["scenarios", "--generate", "--size", "10", "--fires", "3"];
    let seed = ["--seed", "5"];
    let out = run(&[&generate[..], &seed, &["--out", path(&f)]].concat());
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let text = std::fs::read_to_string(&f).unwrap();
    assert!(text.starts_with("name = \"gen-10-3-5\""), "{text}");
    // The same seed to standard output gives the same file.
    let again = run(&[&generate[..], &seed].concat());
    assert_eq!(String::from_utf8(again.stdout).unwrap(), text);

    // Every command takes it.
    let scenario = ["--scenario", path(&f)];
    let mission = ["sim", "--uavs", "2", "--seed", "1", "--json"];
    let sim = run(&[&mission[..], &scenario].concat());
    let v: serde_json::Value = serde_json::from_slice(&sim.stdout).unwrap();
    assert!(v["ticks"].as_u64().unwrap() > 0, "{v}");
    let csv = d.join("t.csv");
    let sync = ["--max-uavs", "3", "--modes", "sync", "--csv", path(&csv)];
    let t2 = table2(&[&sync[..], &scenario].concat());
    assert_eq!(t2.status.code(), Some(0), "{t2:?}");
    let table = std::fs::read_to_string(&csv).unwrap();
    assert!(table.contains("gen-10-3-5"), "{table}");
}

#[test]
fn a_bad_generate_request_is_one_line_and_exit_two() {
    let err = refused(&["scenarios", "--generate", "--size", "80", "--fires", "3"]);
    assert_eq!(
        err.trim(),
        "launch: --size 80 is out of range: a generated map is 8 to 64 cells wide"
    );
    refused(&["scenarios", "--size", "20"]);
}
