//! Line plots as PNG (plotters): log-scale y for divergence histories, log-log scatter for
//! the accuracy-versus-time front.
use crate::HarnessError;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// The font every plot's text uses, bundled (DejaVu Sans, fonts/DejaVuSans-LICENSE.txt) so
/// that plots need no system font library.
const FONT: &[u8] = include_bytes!("../fonts/DejaVuSans.ttf");

pub(crate) fn register_font() -> Result<(), HarnessError> {
    static ONCE: Once = Once::new();
    let mut res = Ok(());
    ONCE.call_once(|| {
        res = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).map_err(|_| "the bundled font is invalid".to_string());
    });
    res.map_err(Into::into)
}

/// One named series of (x, y) points.
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
}

/// Lines with a logarithmic y axis. Non-positive y values are clamped to `floor`.
pub fn log_lines(path: &Path, title: &str, xlabel: &str, ylabel: &str, series: &[Series], floor: f64) -> Result<(), HarnessError> {
    let err = |e: &dyn std::fmt::Display| e.to_string(); // produce_atomic names the path
    let xs = series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
    let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
    let ys: Vec<f64> = series.iter().flat_map(|s| s.points.iter().map(|p| p.1.max(floor))).collect();
    let (y0, y1) = ys.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &y| (a.min(y), b.max(y)));
    if !x0.is_finite() || !y0.is_finite() {
        return Err(format!("{}: nothing to plot", path.display()).into());
    }
    register_font()?;
    let draw = |target: &Path| -> Result<(), String> {
        let root = BitMapBackend::new(target, (900, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1.max(x0 + 1.0), (y0 / 2.0..y1 * 2.0).log_scale())
            .map_err(|e| err(&e))?;
        chart.configure_mesh().x_desc(xlabel).y_desc(ylabel).y_label_formatter(&|v| format!("{v:.0e}")).draw().map_err(|e| err(&e))?;
        for (i, s) in series.iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            chart
                .draw_series(LineSeries::new(s.points.iter().map(|p| (p.0, p.1.max(floor))), color.stroke_width(2)))
                .map_err(|e| err(&e))?
                .label(s.name.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        }
        chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))
    };
    // Drawn to a temporary name and renamed: a plot is complete or absent.
    tflip_io::atomic::produce_atomic(path, draw).map_err(Into::into)
}

/// Points with logarithmic x and y axes (time against error).
pub fn log_scatter(path: &Path, title: &str, xlabel: &str, ylabel: &str, series: &[Series]) -> Result<(), HarnessError> {
    let err = |e: &dyn std::fmt::Display| e.to_string(); // produce_atomic names the path
    let all: Vec<(f64, f64)> = series.iter().flat_map(|s| s.points.iter().copied()).filter(|p| p.0 > 0.0 && p.1 > 0.0).collect();
    if all.is_empty() {
        return Err(format!("{}: nothing to plot", path.display()).into());
    }
    let (x0, x1) = all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (y0, y1) = all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1), b.max(p.1)));
    register_font()?;
    let draw = |target: &Path| -> Result<(), String> {
        let root = BitMapBackend::new(target, (900, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d((x0 / 1.5..x1 * 1.5).log_scale(), (y0 / 3.0..y1 * 3.0).log_scale())
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc(xlabel)
            .y_desc(ylabel)
            .x_label_formatter(&|v| format!("{v:.1e}"))
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()
            .map_err(|e| err(&e))?;
        for (i, s) in series.iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            chart
                .draw_series(s.points.iter().filter(|p| p.0 > 0.0 && p.1 > 0.0).map(|p| Circle::new(*p, 5, color.filled())))
                .map_err(|e| err(&e))?
                .label(s.name.clone())
                .legend(move |(x, y)| Circle::new((x + 10, y), 5, color.filled()));
        }
        chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))
    };
    // Drawn to a temporary name and renamed: a plot is complete or absent.
    tflip_io::atomic::produce_atomic(path, draw).map_err(Into::into)
}
