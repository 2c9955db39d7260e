//! End to end: the built `fire-world` binary on a shipped scenario, a
//! user's file and a broken file.

use std::path::PathBuf;
use std::process::{Command, Output};

fn fire_world(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fire-world"))
        .args(args)
        .output()
        .expect("the built binary runs")
}

/// `text` written as `name` in a fresh folder for test `test`.
fn file(test: &str, name: &str, text: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("fire-world-cli")
        .join(test);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("the target tmp dir is writable");
    let path = d.join(name);
    std::fs::write(&path, text).expect("the target tmp dir is writable");
    path
}

/// The one line on stderr of a run that had to exit 2, with nothing on stdout.
fn one_line_error(out: &Output) -> String {
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stdout.is_empty());
    let err = String::from_utf8(out.stderr.clone()).unwrap();
    assert_eq!(err.lines().count(), 1, "{err}");
    err
}

fn json(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object")
}

#[test]
fn burn_s1_prints_the_whole_forest_burnt_out() {
    // Pinned in the library tests: S1 with no UAVs ends at state 3039.
    let v = json(&fire_world(&[
        "burn",
        "--scenario",
        "S1",
        "--json",
        "--seed",
        "3",
    ]));
    assert_eq!(v["ticks"], 3039);
    assert_eq!(v["fuel"], 0);
    assert_eq!(v["burnt_out"], 50);
    assert_eq!(v["max_burning"], 26);
    assert_eq!(v["success"], false);
}

#[test]
fn burn_reads_a_user_scenario_file() {
    // A 5 x 4 map with 5 forest cells, (1,1) (3,1) and (1,2) (2,2) (3,2),
    // the obstacle (2,1) between the bottom two. A High cell grows every
    // 333 ticks and burns out at its second growth (6 - 3 - 3), lighting its
    // unburnt neighbours at the first: the fire walks around the obstacle.
    let path = file(
        "user_file",
        "tiny.toml",
        "name = \"tiny\"\nmap = \"\"\"\n#####\n#...B\n#.O.#\n#####\n\"\"\"\n\
         fires = [{ cell = [1, 1], intensity = \"H\" }]\n[params]\nmin_fuel = 0\n",
    );
    let v = json(&fire_world(&[
        "burn",
        "--scenario",
        path.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(v["burnt_out"], 5);
    assert_eq!(v["fuel"], 0);
    // (1,1) lit 0; (1,2) 333; (2,2) 666; (3,2) 999; (3,1) 1332, out at 1998.
    assert_eq!(v["ticks"], 1998);
    let human = fire_world(&["burn", "--scenario", path.to_str().unwrap()]);
    let text = String::from_utf8(human.stdout).unwrap();
    assert!(
        text.starts_with("tiny: no UAVs, ended at tick 1998"),
        "{text}"
    );
}

#[test]
fn a_broken_file_exits_2_with_one_line_naming_file_and_line() {
    let path = file(
        "broken_file",
        "broken.toml",
        "name = \"broken\"\nfires = [\n  { cell = [3, 6], intensity = \"H\" },\n]\n",
    );
    let out = fire_world(&["burn", "--scenario", path.to_str().unwrap(), "--json"]);
    let err = one_line_error(&out);
    assert!(
        err.contains(&format!("{}:3:", path.display())),
        "names file and line: {err}"
    );
    assert!(err.contains("obstacle"), "{err}");
}

#[test]
fn a_bad_flag_exits_2_with_one_line() {
    let err = one_line_error(&fire_world(&["burn", "--scenario", "S1", "--jsn"]));
    assert_eq!(
        err,
        "fire-world: unexpected argument '--jsn' found (see --help)\n"
    );
}

#[test]
fn a_run_of_an_unknown_mode_exits_2_with_one_line_naming_the_modes() {
    let err = one_line_error(&fire_world(&["run", "--run", "r1", "--mode", "banana"]));
    assert_eq!(
        err,
        "fire-world: invalid value 'banana' for '--mode <MODE>': one of sync, nonsync (see --help)\n"
    );
}
