//! `levels.png`: one pour as the paper's Fig. 3(B) draws it: the liquid
//! level and the foam top by vision over time, the controller's own level,
//! the target line, the stages shaded behind, and the tilt on a second
//! axis. Drawn with plotters into a buffer, encoded with `image`; text in
//! DejaVu Sans, embedded, so no system font is needed.

use crate::run_folder::Row;
use plotters::prelude::*;
use plotters::style::FontStyle;
use shared_types::Stage;
use std::path::Path;

/// The picture's size, px.
const WIDTH_PX: u32 = 1200;
const HEIGHT_PX: u32 = 700;

/// One drawn curve: its name, colour, width (px) and value of a row.
type Curve = (&'static str, RGBColor, u32, fn(&Row) -> f64);

/// A stage is named on the plot when it spans at least this share of it.
const STAGE_NAME_MIN_SHARE: f64 = 0.06;

/// DejaVu Sans (Bitstream Vera licence: `launch/assets/DejaVuSans-LICENSE.txt`).
static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// The shade of each stage that moves the can (upright ones stay white).
fn stage_colour(stage: Stage) -> Option<RGBColor> {
    match stage {
        Stage::InitialPour => Some(RGBColor(255, 224, 178)),
        Stage::Pouring => Some(RGBColor(200, 230, 201)),
        Stage::CalibrationHold => Some(RGBColor(178, 223, 219)),
        Stage::HoldForFoam => Some(RGBColor(255, 249, 196)),
        Stage::SettleWait => Some(RGBColor(225, 190, 231)),
        Stage::Returning => Some(RGBColor(187, 222, 251)),
        Stage::Settling => Some(RGBColor(236, 239, 241)),
        Stage::Idle | Stage::PrePour | Stage::Finished => None,
    }
}

/// Spans of consecutive rows in one stage: (from s, to s, stage).
fn stage_spans(rows: &[Row]) -> Vec<(f64, f64, Stage)> {
    let mut spans: Vec<(f64, f64, Stage)> = Vec::new();
    for r in rows {
        match spans.last_mut() {
            Some(last) if last.2 == r.stage => last.1 = r.time_s,
            Some(last) => {
                last.1 = r.time_s;
                spans.push((r.time_s, r.time_s, r.stage));
            }
            None => spans.push((r.time_s, r.time_s, r.stage)),
        }
    }
    spans
}

/// Draws `rows` into a PNG at `path`; the error is one line.
pub fn levels_png(path: &Path, title: &str, target_pct: f64, rows: &[Row]) -> Result<(), String> {
    plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
        .map_err(|_| "the embedded font is not a font".to_string())?;
    let mut buffer = vec![0u8; (WIDTH_PX * HEIGHT_PX * 3) as usize];
    draw(&mut buffer, title, target_pct, rows).map_err(|e| format!("drawing: {e}"))?;
    image::save_buffer(path, &buffer, WIDTH_PX, HEIGHT_PX, image::ColorType::Rgb8)
        .map_err(|e| format!("{}: {e}", path.display()))
}

fn draw(
    buffer: &mut [u8],
    title: &str,
    target_pct: f64,
    rows: &[Row],
) -> Result<(), Box<dyn std::error::Error>> {
    let root = BitMapBackend::with_buffer(buffer, (WIDTH_PX, HEIGHT_PX)).into_drawing_area();
    root.fill(&WHITE)?;
    let t_end_s = rows.last().map_or(1.0, |r| r.time_s).max(1.0);
    let tilt_max_deg = rows
        .iter()
        .map(|r| r.tilt_deg)
        .fold(90.0_f64, f64::max)
        .ceil();
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .right_y_label_area_size(60)
        .build_cartesian_2d(0.0..t_end_s, 0.0..100.0)?
        .set_secondary_coord(0.0..t_end_s, 0.0..tilt_max_deg);
    chart
        .configure_mesh()
        .x_desc("robot time, s")
        .y_desc("level, % of the container's height")
        .label_style(("sans-serif", 15))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    chart
        .configure_secondary_axes()
        .y_desc("tilt, deg")
        .label_style(("sans-serif", 15))
        .draw()?;
    let spans = stage_spans(rows);
    chart.draw_series(spans.iter().filter_map(|&(t0, t1, stage)| {
        stage_colour(stage).map(|c| Rectangle::new([(t0, 0.0), (t1, 100.0)], c.filled()))
    }))?;
    // Each shaded stage named at its foot, where it is wide enough to read.
    chart.draw_series(
        spans
            .iter()
            .filter(|&&(t0, t1, stage)| {
                stage_colour(stage).is_some() && t1 - t0 > STAGE_NAME_MIN_SHARE * t_end_s
            })
            .map(|&(t0, _, stage)| {
                Text::new(stage.name(), (t0, 1.5), ("sans-serif", 13).into_font())
            }),
    )?;
    let line = |colour: RGBColor, width: u32| ShapeStyle::from(colour).stroke_width(width);
    let target = line(RGBColor(198, 40, 40), 2);
    chart
        .draw_series(LineSeries::new(
            [(0.0, target_pct), (t_end_s, target_pct)],
            target,
        ))?
        .label(format!("target {target_pct} %"))
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 24, y)], target));
    let series: [Curve; 3] = [
        ("foam top (vision)", RGBColor(161, 136, 127), 2, |r| {
            r.foam_pct_vision
        }),
        ("liquid (vision)", RGBColor(21, 101, 192), 2, |r| {
            r.liquid_pct_vision
        }),
        (
            "liquid (controller, between frames)",
            RGBColor(0, 150, 136),
            1,
            |r| r.liquid_pct_controller,
        ),
    ];
    for (name, colour, width, value) in series {
        let style = line(colour, width);
        chart
            .draw_series(LineSeries::new(
                rows.iter().map(|r| (r.time_s, value(r))),
                style,
            ))?
            .label(name)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 24, y)], style));
    }
    let tilt = line(BLACK, 1);
    chart
        .draw_secondary_series(LineSeries::new(
            rows.iter().map(|r| (r.time_s, r.tilt_deg)),
            tilt,
        ))?
        .label("tilt (right axis)")
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 24, y)], tilt));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(time_s: f64, stage: Stage) -> Row {
        Row {
            time_s,
            tilt_deg: 10.0 * time_s,
            tilt_goal_deg: 10.0 * time_s,
            liquid_pct_vision: 5.0 * time_s,
            foam_pct_vision: 6.0 * time_s,
            liquid_pct_controller: 5.0 * time_s,
            volume_ml_scale: Some(20.0 * time_s),
            model_poured_ml: 21.0 * time_s,
            stage,
        }
    }

    #[test]
    fn stage_spans_join_rows_works() {
        let rows = [
            row(0.0, Stage::PrePour),
            row(0.5, Stage::PrePour),
            row(1.0, Stage::Pouring),
            row(2.0, Stage::Pouring),
            row(3.0, Stage::Returning),
        ];
        assert_eq!(
            stage_spans(&rows),
            vec![
                (0.0, 1.0, Stage::PrePour),
                (1.0, 3.0, Stage::Pouring),
                (3.0, 3.0, Stage::Returning)
            ]
        );
    }

    #[test]
    fn levels_png_writes_a_png_works() {
        let dir = std::env::temp_dir().join(format!("pour-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("levels.png");
        let rows: Vec<Row> = (0..200)
            .map(|k| {
                row(
                    k as f64 * 0.05,
                    if k < 100 {
                        Stage::Pouring
                    } else {
                        Stage::Settling
                    },
                )
            })
            .collect();
        levels_png(&path, "coke into the cup", 60.0, &rows).unwrap();
        let img = image::open(&path).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (WIDTH_PX, HEIGHT_PX));
        // Something was drawn: the plot is not one colour.
        let first = *img.get_pixel(0, 0);
        assert!(img.pixels().any(|p| *p != first));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
