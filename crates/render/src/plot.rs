//! Log–log line plots as PNG (`render converge`'s error curves).
//!
//! `plotters` draws the frame, the grid and the lines into an RGB buffer (its
//! bitmap backend, no font feature); the labels are drawn by a built-in 5×7
//! pixel font (upper-case letters, digits and a few signs), so no font file is
//! needed on any machine. The buffer is saved by `image` (temporary name + rename).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

/// Image size, pixels.
pub const PLOT_WIDTH: u32 = 900;
pub const PLOT_HEIGHT: u32 = 560;
const MARGIN_LEFT: u32 = 80;
const MARGIN_RIGHT: u32 = 270;
const MARGIN_TOP: u32 = 40;
const MARGIN_BOTTOM: u32 = 50;
/// Integer scale of the 5×7 glyphs (2 → 10×14 pixels, 12-pixel advance).
const FONT_SCALE: i32 = 2;

/// One named curve of `(x, y)` points, both > 0.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
}

/// Why a plot could not be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    #[error("nothing to plot: no positive finite point")]
    NoData,
    #[error("drawing the plot failed: {0}")]
    Draw(String),
    #[error("{path}: cannot write the plot: {message}")]
    Write { path: String, message: String },
}

/// Line colours, cycled (Okabe–Ito, distinguishable with colour-vision deficiencies).
const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(0, 0, 0),
];

fn draw_err<E: std::fmt::Debug>(e: E) -> PlotError {
    PlotError::Draw(format!("{e:?}"))
}

/// A decade's label: plain decimals from 10⁻³ to 10⁴, else `1E±k`.
fn decade_label(k: i32) -> String {
    match k {
        -3..=-1 => format!("{:.*}", (-k) as usize, 10f64.powi(k)),
        0..=4 => format!("{}", 10i64.pow(k as u32)),
        _ => format!("1E{k}"),
    }
}

/// `[lo, hi]` widened to whole decades' quarter so the curves do not touch the frame.
fn log_range(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    // A flat curve still needs a non-empty range: half a decade each way.
    let pad = if hi / lo < 1.5 { 3.0 } else { 1.25 };
    Some((lo / pad, hi * pad))
}

/// Draws `series` on log–log axes into a PNG at `path`. Series without a
/// positive point (e.g. an estimator with zero error) are left out.
pub fn write_loglog_png(
    path: &Path,
    series: &[Series],
    title: &str,
    x_label: &str,
    y_label: &str,
) -> Result<(), PlotError> {
    let buffer = render_loglog(series, title, x_label, y_label)?;
    let tmp = path.with_extension("png.tmp");
    let write_err = |e: &dyn std::fmt::Display| PlotError::Write {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    image::save_buffer_with_format(
        &tmp,
        &buffer,
        PLOT_WIDTH,
        PLOT_HEIGHT,
        image::ExtendedColorType::Rgb8,
        image::ImageFormat::Png,
    )
    .map_err(|e| write_err(&e))?;
    std::fs::rename(&tmp, path).map_err(|e| write_err(&e))
}

/// A text to draw after plotters is done with the buffer: top-left pixel, colour.
struct Label {
    x: i32,
    y: i32,
    text: String,
    color: RGBColor,
}

/// The plot as an RGB8 buffer of `PLOT_WIDTH × PLOT_HEIGHT`.
pub fn render_loglog(
    series: &[Series],
    title: &str,
    x_label: &str,
    y_label: &str,
) -> Result<Vec<u8>, PlotError> {
    let good = |p: &&(f64, f64)| p.0 > 0.0 && p.1 > 0.0 && p.0.is_finite() && p.1.is_finite();
    let all = || series.iter().flat_map(|s| s.points.iter().filter(good));
    let series: Vec<&Series> = series
        .iter()
        .filter(|s| s.points.iter().any(|p| good(&p)))
        .collect();
    let (x0, x1) = log_range(all().map(|p| p.0)).ok_or(PlotError::NoData)?;
    let (y0, y1) = log_range(all().map(|p| p.1)).ok_or(PlotError::NoData)?;
    let mut buffer = vec![0u8; (PLOT_WIDTH * PLOT_HEIGHT * 3) as usize];
    let mut labels = Vec::new();
    {
        let root: DrawingArea<BitMapBackend, Shift> =
            BitMapBackend::with_buffer(&mut buffer, (PLOT_WIDTH, PLOT_HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let mut chart = ChartBuilder::on(&root)
            .margin_left(MARGIN_LEFT)
            .margin_right(MARGIN_RIGHT)
            .margin_top(MARGIN_TOP)
            .margin_bottom(MARGIN_BOTTOM)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(draw_err)?;
        let grid = RGBColor(220, 220, 220);
        let dark = RGBColor(90, 90, 90);
        // Grid: every 1, 2, 5 × 10ᵏ; decades labelled.
        for k in (x0.log10().floor() as i32)..=(x1.log10().ceil() as i32) {
            for m in [1.0, 2.0, 5.0] {
                let x = m * 10f64.powi(k);
                if x < x0 || x > x1 {
                    continue;
                }
                let c = if m == 1.0 { dark } else { grid };
                chart
                    .draw_series(LineSeries::new([(x, y0), (x, y1)], c))
                    .map_err(draw_err)?;
                if m == 1.0 {
                    let (px, py) = chart.backend_coord(&(x, y0));
                    let t = decade_label(k);
                    labels.push(Label {
                        x: px - text_width(&t) / 2,
                        y: py + 8,
                        text: t,
                        color: BLACK,
                    });
                }
            }
        }
        for k in (y0.log10().floor() as i32)..=(y1.log10().ceil() as i32) {
            for m in [1.0, 2.0, 5.0] {
                let y = m * 10f64.powi(k);
                if y < y0 || y > y1 {
                    continue;
                }
                let c = if m == 1.0 { dark } else { grid };
                chart
                    .draw_series(LineSeries::new([(x0, y), (x1, y)], c))
                    .map_err(draw_err)?;
                if m == 1.0 {
                    let (px, py) = chart.backend_coord(&(x0, y));
                    let t = decade_label(k);
                    labels.push(Label {
                        x: px - 6 - text_width(&t),
                        y: py - 7,
                        text: t,
                        color: BLACK,
                    });
                }
            }
        }
        // Frame.
        let corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)];
        chart
            .draw_series(LineSeries::new(corners, BLACK.stroke_width(2)))
            .map_err(draw_err)?;
        // The slope −1/2 guide through the first point of the first curve.
        if let Some(&(px, py)) = series.first().and_then(|s| s.points.iter().find(good)) {
            let guide: Vec<(f64, f64)> = [x0, x1]
                .iter()
                .map(|&x| (x, py * (x / px).powf(-0.5)))
                .collect();
            chart
                .draw_series(LineSeries::new(guide, RGBColor(150, 150, 150)))
                .map_err(draw_err)?;
        }
        let legend_x = (PLOT_WIDTH - MARGIN_RIGHT + 16) as i32;
        for (i, s) in series.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            let pts: Vec<(f64, f64)> = s.points.iter().filter(good).copied().collect();
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
                .map_err(draw_err)?;
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
                .map_err(draw_err)?;
            let ly = MARGIN_TOP as i32 + 10 + 22 * i as i32;
            root.draw(&Rectangle::new(
                [(legend_x, ly + 5), (legend_x + 18, ly + 9)],
                color.filled(),
            ))
            .map_err(draw_err)?;
            labels.push(Label {
                x: legend_x + 24,
                y: ly,
                text: s.name.clone(),
                color,
            });
        }
        let gy = MARGIN_TOP as i32 + 10 + 22 * series.len() as i32;
        root.draw(&Rectangle::new(
            [(legend_x, gy + 6), (legend_x + 18, gy + 7)],
            RGBColor(150, 150, 150).filled(),
        ))
        .map_err(draw_err)?;
        labels.push(Label {
            x: legend_x + 24,
            y: gy,
            text: "SLOPE -1/2".into(),
            color: RGBColor(120, 120, 120),
        });
        root.present().map_err(draw_err)?;
    }
    let w = PLOT_WIDTH as i32;
    labels.push(Label {
        x: (w - text_width(title)) / 2,
        y: 12,
        text: title.into(),
        color: BLACK,
    });
    let plot_mid = MARGIN_LEFT as i32 + (w - (MARGIN_LEFT + MARGIN_RIGHT) as i32) / 2;
    labels.push(Label {
        x: plot_mid - text_width(x_label) / 2,
        y: PLOT_HEIGHT as i32 - 20,
        text: x_label.into(),
        color: BLACK,
    });
    labels.push(Label {
        x: 6,
        y: 12,
        text: y_label.into(),
        color: BLACK,
    });
    for l in &labels {
        draw_text(&mut buffer, l.x, l.y, &l.text, l.color);
    }
    Ok(buffer)
}

/// Width of `text` in pixels in the built-in font.
pub fn text_width(text: &str) -> i32 {
    text.chars().count() as i32 * 6 * FONT_SCALE
}

/// Draws `text` (case-folded to upper case) with its top-left at `(x, y)`,
/// clipped to the buffer.
fn draw_text(buffer: &mut [u8], x: i32, y: i32, text: &str, color: RGBColor) {
    let (w, h) = (PLOT_WIDTH as i32, PLOT_HEIGHT as i32);
    for (n, ch) in text.chars().enumerate() {
        let rows = glyph(ch.to_ascii_uppercase());
        let gx = x + n as i32 * 6 * FONT_SCALE;
        for (r, bits) in rows.iter().enumerate() {
            for c in 0..5 {
                if bits & (0x10 >> c) == 0 {
                    continue;
                }
                for dy in 0..FONT_SCALE {
                    for dx in 0..FONT_SCALE {
                        let px = gx + c * FONT_SCALE + dx;
                        let py = y + r as i32 * FONT_SCALE + dy;
                        if px < 0 || py < 0 || px >= w || py >= h {
                            continue;
                        }
                        let i = ((py * w + px) * 3) as usize;
                        buffer[i..i + 3].copy_from_slice(&[color.0, color.1, color.2]);
                    }
                }
            }
        }
    }
}

/// 5×7 glyphs, rows top to bottom, bit 4 = leftmost column (the classic
/// HD44780-style LCD font).
fn glyph(c: char) -> [u8; 7] {
    match c {
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        'A' => [0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'B' => [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E],
        'C' => [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E],
        'D' => [0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C],
        'E' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F],
        'F' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10],
        'G' => [0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F],
        'H' => [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'I' => [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
        'J' => [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C],
        'K' => [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11],
        'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F],
        'M' => [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11],
        'N' => [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11],
        'O' => [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'P' => [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10],
        'Q' => [0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D],
        'R' => [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11],
        'S' => [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E],
        'T' => [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        'U' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'V' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04],
        'W' => [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A],
        'X' => [0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11],
        'Y' => [0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04],
        'Z' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F],
        '.' => [0, 0, 0, 0, 0, 0x0C, 0x0C],
        '-' => [0, 0, 0, 0x1F, 0, 0, 0],
        '+' => [0, 0x04, 0x04, 0x1F, 0x04, 0x04, 0],
        ':' => [0, 0x0C, 0x0C, 0, 0x0C, 0x0C, 0],
        '/' => [0, 0x01, 0x02, 0x04, 0x08, 0x10, 0],
        '(' => [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02],
        ')' => [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08],
        ',' => [0, 0, 0, 0, 0x0C, 0x04, 0x08],
        '=' => [0, 0, 0x1F, 0, 0x1F, 0, 0],
        '_' => [0, 0, 0, 0, 0, 0, 0x1F],
        ' ' => [0; 7],
        _ => [0x0E, 0x11, 0x01, 0x02, 0x04, 0, 0x04],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decade_labels() {
        assert_eq!(decade_label(-2), "0.01");
        assert_eq!(decade_label(0), "1");
        assert_eq!(decade_label(3), "1000");
        assert_eq!(decade_label(-5), "1E-5");
    }

    #[test]
    fn plot_draws_curves_and_rejects_empty_input() {
        let s = vec![Series {
            name: "path".into(),
            points: vec![(1.0, 0.5), (4.0, 0.25), (16.0, 0.125)],
        }];
        let buf = render_loglog(&s, "T", "SPP", "RMSE").unwrap();
        assert_eq!(buf.len(), (PLOT_WIDTH * PLOT_HEIGHT * 3) as usize);
        // The first palette colour (the curve) appears in the image.
        let c = PALETTE[0];
        assert!(buf.chunks(3).any(|p| p == [c.0, c.1, c.2]));
        let empty = vec![Series {
            name: "x".into(),
            points: vec![(0.0, 1.0)],
        }];
        assert!(matches!(
            render_loglog(&empty, "T", "X", "Y"),
            Err(PlotError::NoData)
        ));
    }
}
