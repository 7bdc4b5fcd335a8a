//! Line and scatter panels, stacked into one figure with one legend.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::*;
use crate::error::Result;

/// Draws `panel` in `area`, with its legend beside it where `legend` (a figure of
/// several panels draws one legend for all).
pub(super) fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    legend: bool,
) -> Result<()> {
    let to_plot = |pts: &[(f64, f64)]| -> Vec<(f64, f64)> {
        pts.iter()
            .filter_map(|&(x, y)| Some((panel.x.map(x)?, panel.y.map(y)?)))
            .collect()
    };
    let mapped: Vec<Vec<(f64, f64)>> = panel.series.iter().map(|s| to_plot(&s.points)).collect();
    let outlines: Vec<Vec<(f64, f64)>> = panel.areas.iter().map(|a| to_plot(&a.outline)).collect();
    let data = || mapped.iter().chain(&outlines).flatten();
    let (x0, x1) = bounds(data().map(|p| p.0), panel.x.log);
    // Bands widen the vertical range to show themselves whole.
    let band_edges = panel
        .bands
        .iter()
        .flat_map(|b| [b.lo, b.hi])
        .filter_map(|v| panel.y.map(v));
    let (y0, y1) = bounds(data().map(|p| p.1).chain(band_edges), panel.y.log);
    let entries = panel_entries(panel);
    let (w, _) = area.dim_in_pixel();
    let (plot, legend_area) = if entries.is_empty() || !legend {
        (area.clone(), None)
    } else {
        let (p, l) = area.split_horizontally(w.saturating_sub(legend_width(&entries)));
        (p, Some(l))
    };
    let (xt, xf) = axis_ticks(&panel.x, x0, x1);
    let (yt, yf) = axis_ticks(&panel.y, y0, y1);
    let mut chart = ChartBuilder::on(&plot)
        .caption(typeset(&panel.title), ("sans-serif", 19))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(78)
        .build_cartesian_2d(Ticked::new(x0, x1, xt), Ticked::new(y0, y1, yt))
        .map_err(draw_err)?;
    let (xa, ya) = (panel.x.clone(), panel.y.clone());
    chart
        .configure_mesh()
        .x_desc(typeset(&panel.x.label))
        .y_desc(typeset(&panel.y.label))
        .x_label_formatter(&|v| xf.write(xa.value(*v)))
        .y_label_formatter(&|v| yf.write(ya.value(*v)))
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .bold_line_style(RGBColor(225, 225, 225))
        .draw()
        .map_err(draw_err)?;
    for b in &panel.bands {
        let (Some(lo), Some(hi)) = (panel.y.map(b.lo), panel.y.map(b.hi)) else {
            continue;
        };
        let (lo, hi) = (lo.clamp(y0, y1), hi.clamp(y0, y1));
        if hi > lo {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x0, lo), (x1, hi)],
                    tint(b.color, 0.3).filled(),
                )))
                .map_err(draw_err)?;
        }
    }
    for (a, outline) in panel.areas.iter().zip(&outlines) {
        if outline.len() >= 3 {
            chart
                .draw_series(std::iter::once(Polygon::new(
                    outline.clone(),
                    a.color.mix(0.25).filled(),
                )))
                .map_err(draw_err)?;
        }
    }
    for (s, pts) in panel.series.iter().zip(&mapped) {
        let color = s.color;
        match s.style {
            Style::Line => {
                chart
                    .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
                    .map_err(draw_err)?;
            }
            Style::Dashed | Style::Dotted => {
                let (dash, gap) = if s.style == Style::Dashed {
                    (8, 6)
                } else {
                    (2, 4)
                };
                chart
                    .draw_series(DashedLineSeries::new(
                        pts.iter().copied(),
                        dash,
                        gap,
                        color.stroke_width(2),
                    ))
                    .map_err(draw_err)?;
            }
            Style::Points => {
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))
                    .map_err(draw_err)?;
            }
            Style::Rings => {
                chart
                    .draw_series(
                        pts.iter()
                            .map(|&p| Circle::new(p, 5, color.stroke_width(2))),
                    )
                    .map_err(draw_err)?;
            }
            Style::Dots => {
                chart
                    .draw_series(pts.iter().map(|&p| Circle::new(p, 1, color.filled())))
                    .map_err(draw_err)?;
            }
        }
    }
    for m in &panel.markers {
        if let Some(xm) = panel.x.map(m.x) {
            chart
                .draw_series(DashedLineSeries::new(
                    [(xm, y0), (xm, y1)],
                    3,
                    4,
                    m.color.stroke_width(1),
                ))
                .map_err(draw_err)?;
        }
    }
    let note_style = ("sans-serif", 13).into_font().color(&BLACK);
    for n in &panel.notes {
        if let (Some(x), Some(y)) = (panel.x.map(n.at.0), panel.y.map(n.at.1)) {
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at((x, y))
                        + Text::new(typeset(&n.text), (6, -16), note_style.clone()),
                ))
                .map_err(draw_err)?;
        }
    }
    draw_minor_ticks(&mut chart, (&panel.x, &panel.y))?;
    if !panel.message.is_empty() {
        let (pw, ph) = plot.dim_in_pixel();
        let text = typeset(&panel.message);
        let width = 7 * text.chars().count() as i32;
        plot.draw(&Text::new(
            text,
            ((pw as i32 - width) / 2, ph as i32 / 3),
            ("sans-serif", 16).into_font().color(&BLACK),
        ))
        .map_err(draw_err)?;
    }
    if let Some(l) = legend_area {
        draw_legend(&l, &entries, 50)?;
    }
    Ok(())
}

pub(super) struct LinePlots<'a>(&'a [Panel]);

impl Figure for LinePlots<'_> {
    /// One panel: its legend beside it. Several, stacked: one legend for the figure, in
    /// a column on the right, each entry once.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        if self.0.len() <= 1 {
            if let Some(p) = self.0.first() {
                draw_panel(root, p, true)?;
            }
            return Ok(());
        }
        let mut entries: Vec<(String, Swatch)> = Vec::new();
        for e in self.0.iter().flat_map(panel_entries) {
            if !entries.iter().any(|(n, _)| *n == e.0) {
                entries.push(e);
            }
        }
        let (w, _) = root.dim_in_pixel();
        let (panels, legend) = if entries.is_empty() {
            (root.clone(), None)
        } else {
            let (p, l) = root.split_horizontally(w.saturating_sub(legend_width(&entries)));
            (p, Some(l))
        };
        let areas = panels.split_evenly((self.0.len(), 1));
        for (area, panel) in areas.iter().zip(self.0) {
            draw_panel(area, panel, false)?;
        }
        if let Some(l) = legend {
            draw_legend(&l, &entries, 50)?;
        }
        Ok(())
    }
}

/// Writes `panels` stacked vertically into one figure of `size` pixels.
pub(super) fn line_plots(path: &Path, size: (u32, u32), panels: &[Panel]) -> Result<()> {
    render(path, size, &LinePlots(panels))
}
