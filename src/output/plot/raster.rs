//! Rasters of categorical labels (basins of attraction), with markers on them.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::*;
use crate::error::Result;

impl Figure for LabelRaster<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let height = self.labels.len() / self.width.max(1);
        let mut entries: Vec<(String, Swatch)> = self
            .names
            .iter()
            .enumerate()
            .map(|(k, n)| (n.clone(), Swatch::Fill(label_color(k))))
            .collect();
        if !self.markers.is_empty() {
            entries.push((
                "ringed k: attractor k's strobe points".into(),
                Swatch::Marker(WHITE),
            ));
        }
        let (w, _) = root.dim_in_pixel();
        let (main, legend) = root.split_horizontally(w.saturating_sub(legend_width(&entries)));
        let (xr, yr) = (self.x_range, self.y_range);
        let (xt, xf) = axis_ticks(&self.x, xr.0, xr.1);
        let (yt, yf) = axis_ticks(&self.y, yr.0, yr.1);
        let caption = if self.subtitle.is_empty() {
            self.title.clone()
        } else {
            format!("{} ({})", self.title, self.subtitle)
        };
        let mut chart = ChartBuilder::on(&main)
            .caption(typeset(&caption), ("sans-serif", 17))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(80)
            .build_cartesian_2d(Ticked::new(xr.0, xr.1, xt), Ticked::new(yr.0, yr.1, yt))
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(typeset(&self.x.label))
            .y_desc(typeset(&self.y.label))
            .x_label_formatter(&|v| xf.write(*v))
            .y_label_formatter(&|v| yf.write(*v))
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .draw()
            .map_err(draw_err)?;
        let dx = (xr.1 - xr.0) / self.width.max(1) as f64;
        let dy = (yr.1 - yr.0) / height.max(1) as f64;
        chart
            .draw_series(self.labels.iter().enumerate().map(|(k, &l)| {
                let (i, j) = ((k % self.width) as f64, (k / self.width) as f64);
                let x0 = xr.0 + i * dx;
                let y0 = yr.0 + j * dy;
                Rectangle::new([(x0, y0), (x0 + dx, y0 + dy)], label_color(l).filled())
            }))
            .map_err(draw_err)?;
        let number = ("sans-serif", 15).into_font().color(&BLACK);
        for (label, points) in self.markers {
            let inside = points
                .iter()
                .filter(|(x, y)| (xr.0..=xr.1).contains(x) && (yr.0..=yr.1).contains(y));
            for &p in inside {
                chart
                    .draw_series([
                        Circle::new(p, 11, WHITE.filled()),
                        Circle::new(p, 11, BLACK.stroke_width(2)),
                    ])
                    .map_err(draw_err)?;
                let text = label.to_string();
                let shift = 4 * text.len() as i32;
                chart
                    .draw_series(std::iter::once(
                        EmptyElement::at(p) + Text::new(text, (-shift, -5), number.clone()),
                    ))
                    .map_err(draw_err)?;
            }
        }
        draw_legend(&legend, &entries, 50)
    }
}

/// Writes a label raster of `size` pixels.
pub(super) fn label_raster(path: &Path, size: (u32, u32), raster: &LabelRaster<'_>) -> Result<()> {
    render(path, size, raster)
}
