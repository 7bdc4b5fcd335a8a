//! Heatmaps: continuous (linear or log), signed (diverging about zero, with a contour)
//! and discrete (one colour per value) quantities over a grid of cells, with a colour bar
//! or a legend, and curves over the cells.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::*;
use crate::error::Result;

/// Grey of cells without a value on a signed scale (where white is zero).
const NO_VALUE_GREY: RGBColor = RGBColor(200, 200, 200);

/// Cell edges around centres `c` (geometric midpoints on a log axis).
pub(super) fn edges(axis: &Axis, c: &[f64]) -> Vec<f64> {
    let m: Vec<f64> = c.iter().map(|&v| axis.map(v).unwrap_or(0.0)).collect();
    let n = m.len();
    if n == 1 {
        return vec![m[0] - 0.5, m[0] + 0.5];
    }
    let mut e = Vec::with_capacity(n + 1);
    e.push(m[0] - 0.5 * (m[1] - m[0]));
    for w in m.windows(2) {
        e.push(0.5 * (w[0] + w[1]));
    }
    e.push(m[n - 1] + 0.5 * (m[n - 1] - m[n - 2]));
    e
}

/// Viridis-like colour ramp for `t` in [0, 1].
pub(super) fn ramp(t: f64) -> RGBColor {
    const STOPS: [(f64, [f64; 3]); 5] = [
        (0.0, [68.0, 1.0, 84.0]),
        (0.25, [59.0, 82.0, 139.0]),
        (0.5, [33.0, 145.0, 140.0]),
        (0.75, [94.0, 201.0, 98.0]),
        (1.0, [253.0, 231.0, 37.0]),
    ];
    let t = t.clamp(0.0, 1.0);
    let k = STOPS.iter().rposition(|s| s.0 <= t).unwrap_or(0).min(3);
    let (a, b) = (STOPS[k], STOPS[k + 1]);
    let s = (t - a.0) / (b.0 - a.0);
    let c: [u8; 3] = std::array::from_fn(|i| (a.1[i] + s * (b.1[i] - a.1[i])).round() as u8);
    RGBColor(c[0], c[1], c[2])
}

/// Diverging colour for `t` in [-1, 1]: blue, white at 0, red (as RdBu).
pub(super) fn diverging(t: f64) -> RGBColor {
    let t = t.clamp(-1.0, 1.0);
    let (end, s) = if t < 0.0 {
        ([33.0, 102.0, 172.0], -t)
    } else {
        ([178.0, 24.0, 43.0], t)
    };
    let c: [u8; 3] = std::array::from_fn(|i| (255.0 + s * (end[i] - 255.0)).round() as u8);
    RGBColor(c[0], c[1], c[2])
}

/// The cell edges, in plot coordinates, where a grid of `values` (`nx` across) crosses
/// `level`: between a cell below it and a neighbour at or above it.
pub(super) fn contour_edges(
    values: &[f64],
    nx: usize,
    ex: &[f64],
    ey: &[f64],
    level: f64,
) -> Vec<[(f64, f64); 2]> {
    let ny = values.len() / nx.max(1);
    let side = |v: f64| v.is_finite().then_some(v >= level);
    let mut edges = Vec::new();
    for iy in 0..ny {
        for ix in 0..nx {
            let Some(here) = side(values[iy * nx + ix]) else {
                continue;
            };
            if ix + 1 < nx && side(values[iy * nx + ix + 1]).is_some_and(|r| r != here) {
                edges.push([(ex[ix + 1], ey[iy]), (ex[ix + 1], ey[iy + 1])]);
            }
            if iy + 1 < ny && side(values[(iy + 1) * nx + ix]).is_some_and(|u| u != here) {
                edges.push([(ex[ix], ey[iy + 1]), (ex[ix + 1], ey[iy + 1])]);
            }
        }
    }
    edges
}

impl Figure for Heatmap<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let (values, log, discrete, signed) = match self.values {
            Values::Continuous { values, log } => (values, log, false, false),
            Values::Discrete { values } => (values, false, true, false),
            Values::Signed { values } => (values, false, false, true),
        };
        let tv = |v: f64| {
            if log {
                (v > 0.0 && v.is_finite()).then(|| v.log10())
            } else {
                v.is_finite().then_some(v)
            }
        };
        let missing = values.iter().any(|v| tv(*v).is_none());
        // Discrete values and their colours.
        let mut levels: Vec<i64> = if discrete {
            values
                .iter()
                .filter(|v| v.is_finite())
                .map(|v| v.round() as i64)
                .collect()
        } else {
            Vec::new()
        };
        levels.sort_unstable();
        levels.dedup();
        let level_color = |v: i64| -> RGBColor {
            let k = levels.iter().position(|&l| l == v).unwrap_or(0);
            if levels.len() <= 1 {
                ramp(0.35)
            } else {
                ramp(k as f64 / (levels.len() - 1) as f64)
            }
        };
        let (lo, hi) = values
            .iter()
            .filter_map(|&v| tv(v))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        let (lo, hi) = if lo.is_finite() {
            if signed {
                // Symmetric about zero, so white is zero.
                let m = lo.abs().max(hi.abs());
                if m > 0.0 { (-m, m) } else { (-1.0, 1.0) }
            } else if hi > lo {
                (lo, hi)
            } else {
                (lo - 0.5, hi + 0.5)
            }
        } else if signed {
            (-1.0, 1.0)
        } else {
            (0.0, 1.0)
        };
        let scale = |t: f64| -> RGBColor {
            if signed {
                diverging(t / hi)
            } else {
                ramp((t - lo) / (hi - lo))
            }
        };
        let color_of = |v: f64| -> Option<RGBColor> {
            let t = tv(v)?;
            Some(if discrete {
                level_color(v.round() as i64)
            } else {
                scale(t)
            })
        };
        let mut entries: Vec<(String, Swatch)> = levels
            .iter()
            .map(|&l| (l.to_string(), Swatch::Fill(level_color(l))))
            .collect();
        if missing {
            entries.push(if signed {
                (
                    format!("grey: {}", self.missing),
                    Swatch::Fill(NO_VALUE_GREY),
                )
            } else {
                (format!("white: {}", self.missing), Swatch::Empty)
            });
        }
        let ex = edges(&self.x, self.xs);
        let ey = edges(&self.y, self.ys);
        let nx = self.xs.len();
        let contour_lines = self.contour.as_ref().map(|(level, name)| {
            let level = if log { level.log10() } else { *level };
            let scaled: Vec<f64> = values.iter().map(|&v| tv(v).unwrap_or(f64::NAN)).collect();
            let lines = contour_edges(&scaled, nx, &ex, &ey, level);
            // A level the map never crosses is said, not left to be looked for.
            let name = if lines.is_empty() {
                format!("{name} (not crossed)")
            } else {
                name.clone()
            };
            (level, name, lines)
        });
        if let Some((_, name, _)) = &contour_lines {
            entries.push((name.clone(), Swatch::Line(BLACK, Style::Line)));
        }
        let (w, _) = root.dim_in_pixel();
        let notes = if self.contour.is_some() { 2 } else { 1 };
        let side = if discrete {
            legend_width(&entries).max(130)
        } else {
            legend_width(&entries[entries.len().saturating_sub(notes)..]).max(170)
        };
        let (main, bar) = root.split_horizontally(w.saturating_sub(side));
        let (xt, xf) = axis_ticks(&self.x, ex[0], ex[ex.len() - 1]);
        let (yt, yf) = axis_ticks(&self.y, ey[0], ey[ey.len() - 1]);
        let mut chart = ChartBuilder::on(&main)
            .caption(typeset(&self.title), ("sans-serif", 19))
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(78)
            .build_cartesian_2d(
                Ticked::new(ex[0], ex[ex.len() - 1], xt),
                Ticked::new(ey[0], ey[ey.len() - 1], yt),
            )
            .map_err(draw_err)?;
        let (xa, ya) = (self.x.clone(), self.y.clone());
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(typeset(&self.x.label))
            .y_desc(typeset(&self.y.label))
            .x_label_formatter(&|v| xf.write(xa.value(*v)))
            .y_label_formatter(&|v| yf.write(ya.value(*v)))
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .draw()
            .map_err(draw_err)?;
        if signed && missing {
            // White is zero on a signed scale: cells without a value are grey instead.
            chart
                .draw_series(
                    values
                        .iter()
                        .enumerate()
                        .filter(|(_, v)| tv(**v).is_none())
                        .map(|(k, _)| {
                            let (ix, iy) = (k % nx, k / nx);
                            Rectangle::new(
                                [(ex[ix], ey[iy]), (ex[ix + 1], ey[iy + 1])],
                                NO_VALUE_GREY.filled(),
                            )
                        }),
                )
                .map_err(draw_err)?;
        }
        chart
            .draw_series(values.iter().enumerate().filter_map(|(k, &v)| {
                let color = color_of(v)?;
                let (ix, iy) = (k % nx, k / nx);
                Some(Rectangle::new(
                    [(ex[ix], ey[iy]), (ex[ix + 1], ey[iy + 1])],
                    color.filled(),
                ))
            }))
            .map_err(draw_err)?;
        for s in self.overlay {
            let pts = s
                .points
                .iter()
                .filter_map(|&(x, y)| Some((self.x.map(x)?, self.y.map(y)?)));
            chart
                .draw_series(LineSeries::new(pts, s.color.stroke_width(2)))
                .map_err(draw_err)?;
        }
        if let Some((_, _, lines)) = &contour_lines {
            chart
                .draw_series(
                    lines
                        .iter()
                        .map(|e| PathElement::new(e.to_vec(), BLACK.stroke_width(2))),
                )
                .map_err(draw_err)?;
        }
        draw_minor_ticks(&mut chart, (&self.x, &self.y))?;
        let title = ("sans-serif", 15).into_font().color(&BLACK);
        if discrete {
            bar.draw(&Text::new(typeset(&self.value_label), (6, 40), title))
                .map_err(draw_err)?;
            return draw_legend(&bar, &entries, 70);
        }
        // Colour bar, with the missing-value and contour entries under it.
        let (_, bh) = bar.dim_in_pixel();
        let (cb_area, note) = bar.split_vertically(bh.saturating_sub(30 + 20 * notes as u32));
        let (bt, bf) = axis_ticks(
            &Axis {
                label: String::new(),
                log,
            },
            lo,
            hi,
        );
        let mut cb = ChartBuilder::on(&cb_area)
            .margin_top(40)
            .margin_bottom(10)
            .margin_right(40)
            .y_label_area_size(90)
            .build_cartesian_2d(0.0..1.0, Ticked::new(lo, hi, bt))
            .map_err(draw_err)?;
        cb.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_desc(typeset(&self.value_label))
            .y_label_formatter(&|v| bf.write(if log { 10f64.powf(*v) } else { *v }))
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 16))
            .draw()
            .map_err(draw_err)?;
        let steps = 100;
        cb.draw_series((0..steps).map(|i| {
            let a = lo + (hi - lo) * i as f64 / steps as f64;
            let b = lo + (hi - lo) * (i + 1) as f64 / steps as f64;
            Rectangle::new([(0.0, a), (1.0, b)], scale(0.5 * (a + b)).filled())
        }))
        .map_err(draw_err)?;
        if let Some((c, _, _)) = &contour_lines {
            let c = *c;
            if (lo..=hi).contains(&c) {
                cb.draw_series(std::iter::once(PathElement::new(
                    vec![(0.0, c), (1.0, c)],
                    BLACK.stroke_width(2),
                )))
                .map_err(draw_err)?;
            }
        }
        let from = entries.len() - usize::from(missing) - usize::from(self.contour.is_some());
        draw_legend(&note, &entries[from..], 18)?;
        Ok(())
    }
}

/// Writes a heatmap of `size` pixels.
pub(super) fn heatmap(path: &Path, size: (u32, u32), map: &Heatmap<'_>) -> Result<()> {
    render(path, size, map)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diverging_colours_are_white_at_zero() {
        assert_eq!(diverging(0.0), RGBColor(255, 255, 255));
        assert_eq!(diverging(-1.0), RGBColor(33, 102, 172));
        assert_eq!(diverging(1.0), RGBColor(178, 24, 43));
        assert_eq!(diverging(7.0), diverging(1.0));
    }

    #[test]
    fn contours_run_along_cell_edges_that_cross_the_level() {
        // Cells (row-major, 2 across): [-1, 1; -1, 1] cross 0 once per row, along x = 1.
        let ex = [0.0, 1.0, 2.0];
        let ey = [0.0, 1.0, 2.0];
        let edges = contour_edges(&[-1.0, 1.0, -1.0, 1.0], 2, &ex, &ey, 0.0);
        assert_eq!(edges, [[(1.0, 0.0), (1.0, 1.0)], [(1.0, 1.0), (1.0, 2.0)]]);
        // A lone cell above the level is boxed in on its inner sides; a NaN cell has no edge.
        let edges = contour_edges(&[-1.0, -1.0, -1.0, 1.0], 2, &ex, &ey, 0.0);
        assert_eq!(edges.len(), 2, "{edges:?}");
        assert!(contour_edges(&[-1.0, f64::NAN, -1.0, -1.0], 2, &ex, &ey, 0.0).is_empty());
        assert!(contour_edges(&[1.0; 4], 2, &ex, &ey, 0.0).is_empty());
    }
}
