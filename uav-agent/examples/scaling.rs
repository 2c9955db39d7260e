//! The scaling benchmark of docs/synthesis.md: for each scenario file given,
//! synthesizes the whole-grid and the receding-horizon runtimes, verifies
//! every goal, and reports wall time, peak memory (VmHWM of this process,
//! measured in a child per map so maps do not share a peak) and artifact
//! size; `--plot FILE.png` draws the curve.
//!
//! ```text
//! cargo run --release -p uav-agent --no-default-features --example scaling -- \
//!     --plot docs/synthesis-scaling.png maps/g16.toml maps/g24.toml maps/g32.toml
//! ```

use std::process::Command;

/// side, family, seconds, peak MB, artifact MB.
type Row = (u32, String, f64, f64, f64);
/// A panel title and the value it plots.
type Metric = (&'static str, fn(&Row) -> f64);
use std::time::Instant;
use uav_agent::controllers::{ControllerKind, synthesize_watched};
use uav_agent::synth::{Unwatched, workers};

fn vm_hwm_kb() -> u64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    s.lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0)
}

/// One map and family in this process: prints `side family secs hwm_kb bytes verified`.
fn one(path: &str, family: &str, verify: bool) {
    let s = messages::Scenario::load(path).expect("scenario");
    let kind = match family {
        "whole" => ControllerKind::Whole,
        _ => ControllerKind::Rh,
    };
    let t0 = Instant::now();
    let c = synthesize_watched(&s.map, kind, workers(), &Unwatched).expect("synthesis");
    let secs = t0.elapsed().as_secs_f64();
    let bytes = uav_agent::artifact::to_bytes(&s.map, &c.tables()).len();
    let verified = if verify {
        let v = uav_agent::agent::verify_controllers(&c, workers());
        match v {
            Ok(v) => format!("{}", v.goals),
            Err(e) => format!("FAILED:{e}"),
        }
    } else {
        "-".into()
    };
    println!(
        "{} {family} {secs:.2} {} {bytes} {verified}",
        s.map.width(),
        vm_hwm_kb()
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("--stats") {
        stats(&args[1]);
        return;
    }
    if args.first().map(String::as_str) == Some("--one") {
        one(
            &args[1],
            &args[2],
            args.get(3).map(String::as_str) == Some("verify"),
        );
        return;
    }
    let mut plot = None;
    let mut verify = false;
    let mut families = vec!["whole".to_string(), "rh".to_string()];
    let mut maps = Vec::new();
    let mut it = args.into_iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--plot" => plot = it.next(),
            "--verify" => verify = true,
            // Redraw from the rows a run printed (side family seconds peak_MB artifact_MB).
            "--from-rows" => {
                let text =
                    std::fs::read_to_string(it.next().unwrap_or_default()).expect("rows file");
                let rows: Vec<Row> = text
                    .lines()
                    .filter_map(|l| {
                        let v: Vec<&str> = l.split_whitespace().collect();
                        Some((
                            v.first()?.parse().ok()?,
                            v.get(1)?.to_string(),
                            v.get(2)?.parse().ok()?,
                            v.get(3)?.parse().ok()?,
                            v.get(4)?.parse().ok()?,
                        ))
                    })
                    .collect();
                let out = plot.clone().unwrap_or_else(|| "scaling.png".into());
                draw(&out, &rows).expect("plot");
                println!("plot: {out}");
                return;
            }
            "--families" => {
                families = it
                    .next()
                    .unwrap_or_default()
                    .split(',')
                    .map(String::from)
                    .collect()
            }
            _ => maps.push(a),
        }
    }
    let me = std::env::current_exe().expect("own path");
    let mut rows: Vec<Row> = Vec::new();
    println!("side family seconds peak_MB artifact_MB verified_goals");
    for m in &maps {
        for f in &families {
            let mut cmd = Command::new(&me);
            cmd.args(["--one", m, f]);
            if verify {
                cmd.arg("verify");
            }
            let out = cmd.output().expect("child");
            let line = String::from_utf8_lossy(&out.stdout).trim().to_string();
            let v: Vec<&str> = line.split_whitespace().collect();
            if v.len() < 6 {
                eprintln!("{m} {f}: {}", String::from_utf8_lossy(&out.stderr));
                continue;
            }
            let side: u32 = v[0].parse().unwrap_or(0);
            let secs: f64 = v[2].parse().unwrap_or(0.0);
            let mb = v[3].parse::<f64>().unwrap_or(0.0) / 1024.0;
            let amb = v[4].parse::<f64>().unwrap_or(0.0) / 1e6;
            println!("{side} {f} {secs:.2} {mb:.0} {amb:.2} {}", v[5]);
            rows.push((side, f.clone(), secs, mb, amb));
        }
    }
    if let Some(p) = plot {
        draw(&p, &rows).expect("plot");
        println!("plot: {p}");
    }
}

fn draw(path: &str, rows: &[Row]) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    // The bitmap backend has no fonts of its own: register the crate's.
    let _ =
        plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    let root = BitMapBackend::new(path, (1200, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((1, 3));
    let max_side = rows.iter().map(|r| r.0).max().unwrap_or(10) as f64 + 4.0;
    let metrics: [Metric; 3] = [
        ("synthesis wall time (s)", |r| r.2),
        ("peak memory (MB)", |r| r.3),
        ("artifact size (MB)", |r| r.4),
    ];
    for (panel, (title, get)) in panels.iter().zip(metrics) {
        let ymax = rows.iter().map(get).fold(0.0f64, f64::max) * 1.15 + 1e-3;
        let mut chart = ChartBuilder::on(panel)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..max_side, 0.0..ymax)?;
        chart.configure_mesh().x_desc("map side").draw()?;
        for (fam, color) in [("whole", RED), ("rh", BLUE)] {
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.1 == fam)
                .map(|r| (f64::from(r.0), get(r)))
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?
                .label(if fam == "rh" {
                    "receding horizon"
                } else {
                    "whole grid"
                })
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color));
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))?;
        }
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE.mix(0.8))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()?;
    }
    root.present()?;
    Ok(())
}

/// Where receding-horizon synthesis spends its games (for profiling).
fn stats(path: &str) {
    use uav_agent::rh::Form;
    let s = messages::Scenario::load(path).expect("scenario");
    let poses = uav_agent::spec::Poses::new(&s.map);
    let t0 = Instant::now();
    let f = uav_agent::synth::synthesize_rh(
        &s.map,
        &poses,
        match std::env::var("FORM").as_deref() {
            Ok("strict") => Form::Strict,
            Ok("reach") => Form::Reach,
            _ => Form::Mixed,
        },
        &uav_agent::synth::NoClock,
        workers(),
    )
    .expect("rh");
    let secs = t0.elapsed().as_secs_f64();
    let regions: usize = f.chains.iter().map(|c| c.regions.len()).sum();
    let solves: usize = f.reports.iter().map(|r| r.solves).sum();
    let states: usize = f.reports.iter().map(|r| r.states).sum();
    let full = f
        .chains
        .iter()
        .flat_map(|c| {
            let top = c.bands.iter().copied().max().unwrap_or(0);
            c.regions.iter().map(move |r| r.range == (0, top.max(r.j)))
        })
        .filter(|&b| b)
        .count();
    let strict = f.reports.iter().filter(|r| r.form == "strict").count();
    println!(
        "{path}: {secs:.2} s, |Phi| {}, {} chains, {regions} regions ({strict} strict), {solves} solves, {states} states kept, {full} regions over all of Phi",
        poses.len(),
        f.chains.len()
    );
    // What an agent without a controller file pays at a goal's first use:
    // that goal's chain alone, on one thread.
    let mut ms: Vec<f64> = uav_agent::synth::chain_goals(&s.map)
        .into_iter()
        .map(|g| {
            let t = Instant::now();
            uav_agent::rh::synthesize_chain(&poses, g, Form::Mixed, &uav_agent::synth::NoClock)
                .expect("chain");
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    let at = |q: f64| ms[((ms.len() - 1) as f64 * q).round() as usize];
    println!(
        "one goal's chain (lazy first use, one thread): p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms",
        at(0.5),
        at(0.99),
        at(1.0)
    );
}
