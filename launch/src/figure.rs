//! Pictures a person would rather look at than read: time-lapse panels of a
//! mission (like the paper's Fig. 10), the scenarios' initial conditions
//! (Fig. 9), and Table II as a plot.
//!
//! Text is drawn with DejaVu Sans embedded in the binary, so a figure looks
//! the same on any machine and needs no system fonts.

use anyhow::{Context, Result, anyhow};
use messages::{Cell, Heading, Intensity, Map, Terrain, UavState};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// How one cell looks in a panel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CellLook {
    Border,
    Base,
    Obstacle,
    Forest { fuel: u8 },
    Burning { intensity: Intensity, fuel: u8 },
    Extinguished { fuel: u8 },
    BurntOut,
}

/// One panel: the world at a tick, and the UAVs' recent paths.
#[derive(Debug, Clone)]
pub struct Snapshot {
    pub tick: u32,
    /// Indexed by `Map::index`.
    pub cells: Vec<CellLook>,
    pub uavs: Vec<UavState>,
    /// Per UAV, the cells it flew through since the previous panel.
    pub trails: Vec<Vec<Cell>>,
}

impl Snapshot {
    /// The map before anything burns, with `fires` lit.
    pub fn initial(map: &Map, fires: &[(Cell, Intensity)]) -> Snapshot {
        let cells = map
            .cells()
            .map(|c| {
                if let Some((_, i)) = fires.iter().find(|(f, _)| *f == c) {
                    return CellLook::Burning {
                        intensity: *i,
                        fuel: Map::FOREST_FUEL,
                    };
                }
                match map.terrain(c) {
                    Some(Terrain::Forest) => CellLook::Forest {
                        fuel: Map::FOREST_FUEL,
                    },
                    Some(Terrain::Obstacle) => CellLook::Obstacle,
                    Some(Terrain::Base) => CellLook::Base,
                    _ => CellLook::Border,
                }
            })
            .collect();
        Snapshot {
            tick: 0,
            cells,
            uavs: Vec::new(),
            trails: Vec::new(),
        }
    }
}

fn fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // Cannot fail: the bytes are a valid TrueType font shipped by the crate.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}

fn cell_colour(look: CellLook) -> RGBColor {
    match look {
        CellLook::Border => RGBColor(225, 225, 215),
        CellLook::Base => RGBColor(40, 90, 200),
        CellLook::Obstacle => RGBColor(110, 110, 120),
        // Greener with more fuel.
        CellLook::Forest { fuel } => {
            let f = u32::from(fuel.min(6));
            RGBColor(
                (200 - 20 * f) as u8,
                (230 - 8 * f) as u8,
                (160 - 18 * f) as u8,
            )
        }
        CellLook::Burning { intensity, .. } => match intensity {
            Intensity::Low => RGBColor(255, 210, 60),
            Intensity::Medium => RGBColor(250, 130, 30),
            Intensity::High => RGBColor(210, 30, 20),
        },
        CellLook::Extinguished { .. } => RGBColor(150, 200, 240),
        CellLook::BurntOut => RGBColor(45, 40, 40),
    }
}

const UAV_COLOURS: [RGBColor; 10] = [
    RGBColor(0, 90, 255),
    RGBColor(200, 0, 200),
    RGBColor(0, 160, 160),
    RGBColor(255, 255, 255),
    RGBColor(120, 60, 0),
    RGBColor(0, 0, 0),
    RGBColor(255, 0, 120),
    RGBColor(90, 0, 160),
    RGBColor(0, 120, 40),
    RGBColor(255, 140, 200),
];

fn uav_colour(i: usize) -> RGBColor {
    UAV_COLOURS[i % UAV_COLOURS.len()]
}

/// Draws one map panel into `area`, with a caption.
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    map: &Map,
    caption: &str,
    snap: &Snapshot,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (w, h) = area.dim_in_pixel();
    let caption_h = 26i32;
    let side = ((w as i32 - 8) / i32::from(map.width()))
        .min((h as i32 - caption_h - 8) / i32::from(map.height()))
        .max(2);
    let ox = (w as i32 - side * i32::from(map.width())) / 2;
    let oy = caption_h;
    area.draw(&Text::new(
        caption.to_string(),
        (ox, 4),
        ("sans-serif", 18).into_font().color(&BLACK),
    ))
    .map_err(|e| anyhow!("{e}"))?;
    let px = |c: Cell| -> (i32, i32) {
        (
            ox + i32::from(c.x) * side,
            oy + (i32::from(map.height()) - 1 - i32::from(c.y)) * side,
        )
    };
    for c in map.cells() {
        let look = snap.cells[map.index(c)];
        let (x, y) = px(c);
        area.draw(&Rectangle::new(
            [(x, y), (x + side, y + side)],
            cell_colour(look).filled(),
        ))
        .map_err(|e| anyhow!("{e}"))?;
        area.draw(&Rectangle::new(
            [(x, y), (x + side, y + side)],
            RGBColor(90, 90, 90).stroke_width(1),
        ))
        .map_err(|e| anyhow!("{e}"))?;
    }
    let centre = |c: Cell| {
        let (x, y) = px(c);
        (x + side / 2, y + side / 2)
    };
    for (i, trail) in snap.trails.iter().enumerate() {
        if trail.len() > 1 {
            area.draw(&PathElement::new(
                trail.iter().map(|&c| centre(c)).collect::<Vec<_>>(),
                uav_colour(i).stroke_width(2),
            ))
            .map_err(|e| anyhow!("{e}"))?;
        }
    }
    for (i, u) in snap.uavs.iter().enumerate() {
        let (cx, cy) = centre(u.cell);
        let r = (side / 4).max(2);
        // A triangle pointing along the heading.
        let (dx, dy) = match u.heading {
            Heading::N => (0, -1),
            Heading::E => (1, 0),
            Heading::S => (0, 1),
            Heading::W => (-1, 0),
        };
        let tip = (cx + dx * r * 3 / 2, cy + dy * r * 3 / 2);
        let l = (cx - dy * r - dx * r, cy + dx * r - dy * r);
        let rr = (cx + dy * r - dx * r, cy - dx * r - dy * r);
        area.draw(&Polygon::new(vec![tip, l, rr], uav_colour(i).filled()))
            .map_err(|e| anyhow!("{e}"))?;
        area.draw(&PathElement::new(
            vec![tip, l, rr, tip],
            BLACK.stroke_width(1),
        ))
        .map_err(|e| anyhow!("{e}"))?;
    }
    Ok(())
}

/// A legend strip explaining the colours.
fn draw_legend<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let items = [
        ("forest", cell_colour(CellLook::Forest { fuel: 6 })),
        (
            "fire L",
            cell_colour(CellLook::Burning {
                intensity: Intensity::Low,
                fuel: 6,
            }),
        ),
        (
            "fire M",
            cell_colour(CellLook::Burning {
                intensity: Intensity::Medium,
                fuel: 6,
            }),
        ),
        (
            "fire H",
            cell_colour(CellLook::Burning {
                intensity: Intensity::High,
                fuel: 6,
            }),
        ),
        ("put out", cell_colour(CellLook::Extinguished { fuel: 6 })),
        ("burnt out", cell_colour(CellLook::BurntOut)),
        ("obstacle", cell_colour(CellLook::Obstacle)),
        ("base", cell_colour(CellLook::Base)),
    ];
    let mut x = 10;
    for (name, colour) in items {
        area.draw(&Rectangle::new([(x, 8), (x + 18, 26)], colour.filled()))
            .map_err(|e| anyhow!("{e}"))?;
        area.draw(&Rectangle::new(
            [(x, 8), (x + 18, 26)],
            BLACK.stroke_width(1),
        ))
        .map_err(|e| anyhow!("{e}"))?;
        area.draw(&Text::new(
            name,
            (x + 24, 9),
            ("sans-serif", 16).into_font().color(&BLACK),
        ))
        .map_err(|e| anyhow!("{e}"))?;
        x += 24 + 9 * name.len() as i32 + 24;
    }
    Ok(())
}

/// Whitens `root` and writes `title` in bold at `(10, y)` in a band
/// `height` pixels high at its top; returns the area below the band.
fn titled<'a>(
    root: &DrawingArea<BitMapBackend<'a>, Shift>,
    title: &str,
    height: u32,
    y: i32,
) -> Result<DrawingArea<BitMapBackend<'a>, Shift>> {
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let (head, rest) = root.split_vertically(height);
    head.draw(&Text::new(
        title.to_string(),
        (10, y),
        ("sans-serif", 22)
            .into_font()
            .style(FontStyle::Bold)
            .color(&BLACK),
    ))
    .map_err(|e| anyhow!("{e}"))?;
    Ok(rest)
}

/// Draws panels in a grid (up to 3 per row) with a title and a legend.
pub fn draw_panels(
    path: &Path,
    map: &Map,
    title: &str,
    panels: &[(String, Snapshot)],
) -> Result<()> {
    fonts();
    let cols = panels.len().clamp(1, 3);
    let rows = panels.len().div_ceil(cols).max(1);
    let (pw, ph) = (340u32, 366u32);
    let width = (pw * cols as u32).max(820);
    let height = ph * rows as u32 + 80;
    let root = BitMapBackend::new(path, (width, height)).into_drawing_area();
    let rest = titled(&root, title, 44, 10)?;
    let (body, legend) = rest.split_vertically(ph * rows as u32);
    let cells = body.split_evenly((rows, cols));
    for ((caption, snap), area) in panels.iter().zip(cells.iter()) {
        draw_panel(area, map, caption, snap)?;
    }
    draw_legend(&legend)?;
    root.present()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// One scenario/mode point of the Table II plot.
#[derive(Debug, Clone)]
pub struct FleetPoint {
    pub scenario: String,
    pub mode: String,
    pub mean: f64,
    pub std: f64,
    /// The paper's mean minimum N, when there is one.
    pub paper: Option<f64>,
}

/// Mean minimum fleet size per scenario and mode, with one-standard-deviation
/// error bars, beside the paper's values.
pub fn draw_fleet_plot(path: &Path, title: &str, points: &[FleetPoint]) -> Result<()> {
    fonts();
    let (scenarios, modes) = scenarios_and_modes(points);
    let y_max = points
        .iter()
        .map(|p| (p.mean + p.std).max(p.paper.unwrap_or(0.0)))
        .fold(1.0f64, f64::max)
        .ceil()
        + 1.0;
    let root = BitMapBackend::new(path, (900, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
    let n = scenarios.len().max(1) as f64;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(14)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(-0.5f64..n - 0.5, 0f64..y_max)
        .map_err(|e| anyhow!("{e}"))?;
    draw_fleet_mesh(&mut chart, &scenarios)?;
    let slots = (modes.len() * 2).max(1) as f64;
    for (mi, mode) in modes.iter().enumerate() {
        draw_fleet_mode(&mut chart, points, &scenarios, (mi, mode.as_str()), slots)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    root.present()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

/// The scenarios and the modes of `points`, each once, in first-seen order.
fn scenarios_and_modes(points: &[FleetPoint]) -> (Vec<String>, Vec<String>) {
    let mut scenarios: Vec<String> = Vec::new();
    let mut modes: Vec<String> = Vec::new();
    for p in points {
        if !scenarios.contains(&p.scenario) {
            scenarios.push(p.scenario.clone());
        }
        if !modes.contains(&p.mode) {
            modes.push(p.mode.clone());
        }
    }
    (scenarios, modes)
}

/// The fleet plot's chart: scenario slots across, UAVs up.
type FleetChart<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    plotters::coord::cartesian::Cartesian2d<
        plotters::coord::types::RangedCoordf64,
        plotters::coord::types::RangedCoordf64,
    >,
>;

/// The fleet plot's axes: one labelled tick per scenario, no vertical lines.
fn draw_fleet_mesh(chart: &mut FleetChart<'_, '_>, scenarios: &[String]) -> Result<()> {
    let names = scenarios;
    chart
        .configure_mesh()
        .x_labels(scenarios.len().max(1))
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() {
                names[i as usize].clone()
            } else {
                String::new()
            }
        })
        .disable_x_mesh()
        .y_desc("minimum number of UAVs")
        .light_line_style(WHITE)
        .x_desc("scenario")
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    Ok(())
}

/// Mode `mi`'s series: our means with error bars, then the paper's values
/// beside them, in the mode's two of the `slots` per scenario.
fn draw_fleet_mode(
    chart: &mut FleetChart<'_, '_>,
    points: &[FleetPoint],
    scenarios: &[String],
    (mi, mode): (usize, &str),
    slots: f64,
) -> Result<()> {
    let palette = [RGBColor(30, 100, 220), RGBColor(230, 110, 20)];
    let colour = palette[mi % palette.len()];
    let ours: Vec<(f64, f64, f64)> = points
        .iter()
        .filter(|p| p.mode == *mode)
        .filter_map(|p| {
            let si = scenarios.iter().position(|s| s == &p.scenario)?;
            let x = si as f64 - 0.3 + 0.6 * (mi as f64 * 2.0 + 0.5) / slots;
            Some((x, p.mean, p.std))
        })
        .collect();
    chart
        .draw_series(ours.iter().map(|&(x, m, s)| {
            ErrorBar::new_vertical(x, (m - s).max(0.0), m, m + s, colour.filled(), 10)
        }))
        .map_err(|e| anyhow!("{e}"))?
        .label(format!("ours, {mode} (mean, 1 sd)"))
        .legend(move |(x, y)| Circle::new((x + 10, y), 5, colour.filled()));
    chart
        .draw_series(
            ours.iter()
                .map(|&(x, m, _)| Circle::new((x, m), 5, colour.filled())),
        )
        .map_err(|e| anyhow!("{e}"))?;
    let paper: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.mode == *mode)
        .filter_map(|p| {
            let si = scenarios.iter().position(|s| s == &p.scenario)?;
            let x = si as f64 - 0.3 + 0.6 * (mi as f64 * 2.0 + 1.5) / slots;
            Some((x, p.paper?))
        })
        .collect();
    if !paper.is_empty() {
        chart
            .draw_series(
                paper
                    .iter()
                    .map(|&(x, m)| Cross::new((x, m), 7, colour.stroke_width(3))),
            )
            .map_err(|e| anyhow!("{e}"))?
            .label(format!("paper, {mode}"))
            .legend(move |(x, y)| Cross::new((x + 10, y), 6, colour.stroke_width(3)));
    }
    Ok(())
}

/// One line of a sweep plot: a scenario and mode, y per swept value.
#[derive(Debug, Clone)]
pub struct SweepLine {
    pub label: String,
    pub points: Vec<(f64, f64)>,
}

/// Two panels side by side: mean minimum fleet size and mean fuel left,
/// against the swept radio parameter.
pub fn draw_sweep_plot(
    path: &Path,
    title: &str,
    x_desc: &str,
    fleet: &[SweepLine],
    fuel: &[SweepLine],
) -> Result<()> {
    fonts();
    let root = BitMapBackend::new(path, (1240, 480)).into_drawing_area();
    let body = titled(&root, title, 40, 8)?;
    // The legend gets a column of its own so that it never hides a line.
    let (charts, legend) = body.split_horizontally(1240 - 150);
    let colour = |i: usize| Palette99::pick(i).to_rgba();
    for (i, l) in fleet.iter().enumerate() {
        let y = 40 + 22 * i as i32;
        legend
            .draw(&PathElement::new(
                vec![(4, y), (26, y)],
                colour(i).stroke_width(3),
            ))
            .map_err(|e| anyhow!("{e}"))?;
        legend
            .draw(&Text::new(
                l.label.clone(),
                (32, y - 8),
                ("sans-serif", 14).into_font().color(&BLACK),
            ))
            .map_err(|e| anyhow!("{e}"))?;
    }
    let panels = charts.split_evenly((1, 2));
    for (area, (lines, y_desc)) in panels.iter().zip([
        (fleet, "mean minimum number of UAVs"),
        (fuel, "mean fuel left"),
    ]) {
        let xs = lines.iter().flat_map(|l| l.points.iter().map(|p| p.0));
        let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
        let (x0, x1) = if x0.is_finite() && x1 > x0 {
            (x0, x1)
        } else {
            (0.0, 1.0)
        };
        let y1 = lines
            .iter()
            .flat_map(|l| l.points.iter().map(|p| p.1))
            .filter(|y| y.is_finite())
            .fold(1.0f64, f64::max)
            * 1.1;
        let mut chart = ChartBuilder::on(area)
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(x0..x1, 0f64..y1)
            .map_err(|e| anyhow!("{e}"))?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .light_line_style(WHITE)
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        for (i, l) in lines.iter().enumerate() {
            let c = colour(i);
            let pts: Vec<(f64, f64)> = l
                .points
                .iter()
                .copied()
                .filter(|p| p.1.is_finite())
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                .map_err(|e| anyhow!("{e}"))?;
            chart
                .draw_series(pts.into_iter().map(|p| Circle::new(p, 3, c.filled())))
                .map_err(|e| anyhow!("{e}"))?;
        }
    }
    root.present()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn initial_snapshot_lights_the_given_fires() {
        let map = Map::default_map();
        let s = Snapshot::initial(&map, &[(Cell::new(2, 7), Intensity::High)]);
        assert!(matches!(
            s.cells[map.index(Cell::new(2, 7))],
            CellLook::Burning {
                intensity: Intensity::High,
                ..
            }
        ));
        assert_eq!(s.cells[map.index(Cell::new(0, 4))], CellLook::Base);
        assert_eq!(s.cells[map.index(Cell::new(3, 5))], CellLook::Obstacle);
    }

    #[test]
    fn panels_and_plots_are_written_as_png() {
        let dir = std::env::temp_dir().join(format!("launch-figure-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let map = Map::default_map();
        let snap = Snapshot::initial(&map, &[(Cell::new(5, 5), Intensity::Medium)]);
        let p = dir.join("panels.png");
        draw_panels(&p, &map, "test", &[("t = 0".into(), snap)]).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        let q = dir.join("plot.png");
        draw_fleet_plot(
            &q,
            "test",
            &[FleetPoint {
                scenario: "S1".into(),
                mode: "sync".into(),
                mean: 2.5,
                std: 0.5,
                paper: Some(2.95),
            }],
        )
        .unwrap();
        assert_eq!(&std::fs::read(&q).unwrap()[1..4], b"PNG");
        std::fs::remove_dir_all(&dir).ok();
    }
}
