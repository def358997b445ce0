//! Line plots as SVG (the paper's figures), via plotters.

use plotters::prelude::*;

/// One trace of a line plot.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
    /// Draw dashed-looking (thinner, lighter) to set estimates apart from truth.
    pub light: bool,
}

/// What a plot shows.
#[derive(Clone, Debug)]
pub struct LinePlot {
    /// Title on top.
    pub title: String,
    /// x axis label with unit.
    pub x_label: String,
    /// y axis label with unit.
    pub y_label: String,
    /// The traces.
    pub series: Vec<Series>,
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-300 {
        return (lo - 1.0, hi + 1.0);
    }
    (lo, hi)
}

/// Plots stacked one above the other over a shared x axis (each with its own y axis).
#[derive(Clone, Debug)]
pub struct StackedPlot {
    /// Title on top.
    pub title: String,
    /// The panels, top to bottom; each panel's `title` is drawn as its caption and its
    /// `x_label` only under the bottom one.
    pub panels: Vec<LinePlot>,
}

type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

/// Draw one line plot into `area`, over `x` (its own x range when `None`).
fn draw(
    area: &Area<'_>,
    plot: &LinePlot,
    x: Option<(f64, f64)>,
    caption_size: u32,
    err: &dyn Fn(&dyn std::fmt::Display) -> String,
) -> Result<(), String> {
    let (x0, x1) = x.unwrap_or_else(|| {
        range(
            plot.series
                .iter()
                .flat_map(|s| s.points.iter().map(|p| p.0)),
        )
    });
    let (y0, y1) = range(
        plot.series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1)),
    );
    let pad = 0.05 * (y1 - y0);
    let mut chart = ChartBuilder::on(area)
        .caption(&plot.title, ("sans-serif", caption_size))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(75)
        .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(&plot.x_label)
        .y_desc(&plot.y_label)
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(|e| err(&e))?;
    for (i, s) in plot.series.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let style = if s.light {
            color.mix(0.8).stroke_width(1)
        } else {
            color.stroke_width(2)
        };
        chart
            .draw_series(LineSeries::new(s.points.iter().copied(), style))
            .map_err(|e| err(&e))?
            .label(s.label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| err(&e))?;
    Ok(())
}

impl LinePlot {
    /// Render to an SVG file of 1000×600 pixels.
    pub fn write_svg(&self, path: &std::path::Path) -> Result<(), String> {
        let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
        let root = SVGBackend::new(path, (1000, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        draw(&root, self, None, 22, &err)?;
        root.present().map_err(|e| err(&e))?;
        Ok(())
    }
}

impl StackedPlot {
    /// Render to an SVG file 1200 pixels wide, 260 per panel, the panels sharing the x range
    /// of all their points.
    pub fn write_svg(&self, path: &std::path::Path) -> Result<(), String> {
        let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
        let n = self.panels.len().max(1);
        let root = SVGBackend::new(path, (1200, 40 + 260 * n as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let root = root
            .titled(&self.title, ("sans-serif", 24))
            .map_err(|e| err(&e))?;
        let x = range(
            self.panels
                .iter()
                .flat_map(|p| p.series.iter())
                .flat_map(|s| s.points.iter().map(|p| p.0)),
        );
        for (area, panel) in root.split_evenly((n, 1)).iter().zip(&self.panels) {
            draw(area, panel, Some(x), 16, &err)?;
        }
        root.present().map_err(|e| err(&e))?;
        Ok(())
    }
}
