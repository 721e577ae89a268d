//! Backends, the bundled font, and the small drawing helpers every figure uses.

use std::fmt::Display;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use crate::bitmap::GlyphBitMap;
use crate::{Format, PlotError};

/// The font family every text element asks for.
pub(crate) const FAMILY: &str = "sans-serif";

/// Registers DejaVu Sans (regular and bold) under [`FAMILY`], once.
fn register_fonts() -> Result<(), String> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        register_font(FAMILY, FontStyle::Normal, dejavu::sans::regular())
            .and_then(|()| register_font(FAMILY, FontStyle::Bold, dejavu::sans::bold()))
            .map_err(|_| "the bundled DejaVu Sans font does not parse".to_string())
    })
    .clone()
}

/// A figure whose data is computed and which can draw itself on any backend.
pub(crate) trait Figure {
    /// Size in pixels.
    fn size(&self) -> (u32, u32);
    /// Draws onto the whole of `root`.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// Turns any plotters error into its message.
pub(crate) trait Drawn<T> {
    /// The value, or the error's message.
    fn drawn(self) -> Result<T, String>;
}

impl<T, E: Display> Drawn<T> for Result<T, E> {
    fn drawn(self) -> Result<T, String> {
        self.map_err(|e| e.to_string())
    }
}

/// Draws `fig` into `out` with the format's extension and returns that path.
pub(crate) fn render<F: Figure>(fig: &F, out: &Path, format: Format) -> Result<PathBuf, PlotError> {
    let path = out.with_extension(format.extension());
    let fail = |message: String| PlotError::Draw {
        path: path.clone(),
        message,
    };
    register_fonts().map_err(fail)?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| PlotError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    let size = fig.size();
    match format {
        Format::Svg => {
            let root = SVGBackend::new(&path, size).into_drawing_area();
            root.fill(&WHITE).drawn().map_err(fail)?;
            fig.draw(&root).map_err(fail)?;
            root.present().drawn().map_err(fail)?;
        }
        Format::Png => {
            let mut pixels = vec![0u8; 3 * size.0 as usize * size.1 as usize];
            {
                let backend = BitMapBackend::with_buffer(&mut pixels, size);
                let root = GlyphBitMap::new(backend).into_drawing_area();
                root.fill(&WHITE).drawn().map_err(fail)?;
                fig.draw(&root).map_err(fail)?;
                root.present().drawn().map_err(fail)?;
            }
            write_png(&path, size, &pixels)?;
        }
    }
    Ok(path)
}

/// Writes 8-bit RGB `pixels` of `size` as a PNG file.
///
/// plotters' own PNG writer goes through the `image` crate (with JPEG and
/// BMP codecs); the `png` crate alone is a third of the build.
fn write_png(path: &Path, size: (u32, u32), pixels: &[u8]) -> Result<(), PlotError> {
    let file = std::fs::File::create(path).map_err(|source| PlotError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), size.0, size.1);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let written = encoder
        .write_header()
        .and_then(|mut w| {
            w.write_image_data(pixels)?;
            w.finish()
        })
        .map_err(|e| PlotError::Draw {
            path: path.to_path_buf(),
            message: e.to_string(),
        });
    if written.is_err() {
        let _ = std::fs::remove_file(path);
    }
    written
}

/// Text of `size` px in the bundled font.
pub(crate) fn font(size: u32) -> TextStyle<'static> {
    (FAMILY, size).into_font().into()
}

/// Bold text of `size` px.
pub(crate) fn bold(size: u32) -> TextStyle<'static> {
    (FAMILY, size).into_font().style(FontStyle::Bold).into()
}

/// Axis-label size, px.
pub(crate) const LABEL: u32 = 15;
/// Tick-label size, px.
pub(crate) const TICK: u32 = 13;
/// Legend text size, px.
pub(crate) const LEGEND: u32 = 13;

/// Light grey of grid lines and guides.
pub(crate) const GUIDE: RGBColor = RGBColor(150, 150, 150);
/// Colour of the allowable-error line.
pub(crate) const ALLOW: RGBColor = RGBColor(200, 30, 30);

/// Colour of a model whose parameter changed by `change` (relative), on a
/// diverging scale where `extent` is the largest change shown: blues below
/// nominal, reds above, black for nominal.
pub(crate) fn change_colour(change: f64, extent: f64) -> RGBColor {
    if change == 0.0 || extent <= 0.0 {
        return RGBColor(0, 0, 0);
    }
    let t = (change.abs() / extent).clamp(0.0, 1.0);
    let lerp = |a: (f64, f64, f64), b: (f64, f64, f64)| {
        let m = |x: f64, y: f64| (x + (y - x) * t).round() as u8;
        RGBColor(m(a.0, b.0), m(a.1, b.1), m(a.2, b.2))
    };
    if change < 0.0 {
        lerp((90.0, 170.0, 235.0), (15.0, 55.0, 150.0))
    } else {
        lerp((245.0, 150.0, 40.0), (175.0, 20.0, 20.0))
    }
}

/// The `i`-th colour of a categorical palette (for models that are not one
/// parameter changed by one amount); it has no black, which is nominal's.
pub(crate) fn palette(i: usize) -> RGBColor {
    const P: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    P[i % P.len()]
}

/// A rectangle inside a plot, as fractions of its width and height from the
/// top-left corner: `(left, top, right, bottom)`.
pub(crate) type Frac = (f64, f64, f64, f64);

/// Boxes of `w × h` (fractions) in the upper-left, upper-right,
/// lower-left and lower-right corners, then upper and lower middle.
pub(crate) fn corners(w: f64, h: f64) -> [Frac; 6] {
    let m = 0.02;
    let c = 0.5 - 0.5 * w;
    [
        (m, m, m + w, m + h),
        (1.0 - m - w, m, 1.0 - m, m + h),
        (m, 1.0 - m - h, m + w, 1.0 - m),
        (1.0 - m - w, 1.0 - m - h, 1.0 - m, 1.0 - m),
        (c, m, c + w, m + h),
        (c, 1.0 - m - h, c + w, 1.0 - m),
    ]
}

/// The legend position that matches one of [`corners`].
pub(crate) fn legend_position(corner: usize) -> SeriesLabelPosition {
    match corner {
        0 => SeriesLabelPosition::UpperLeft,
        1 => SeriesLabelPosition::UpperRight,
        2 => SeriesLabelPosition::LowerLeft,
        3 => SeriesLabelPosition::LowerRight,
        4 => SeriesLabelPosition::UpperMiddle,
        _ => SeriesLabelPosition::LowerMiddle,
    }
}

/// Whether two boxes overlap.
fn overlap(a: &Frac, b: &Frac) -> bool {
    a.0 < b.2 && b.0 < a.2 && a.1 < b.3 && b.1 < a.3
}

/// Index of the box among `boxes` that the fewest of `points` fall in, for
/// a plot spanning `x` × `y`; boxes overlapping any of `taken` are skipped
/// unless all do. Ties go to the earlier box. Callers pass polylines
/// sampled densely enough that a box between samples is not missed.
pub(crate) fn emptiest(
    points: &[(f64, f64)],
    x: (f64, f64),
    y: (f64, f64),
    boxes: &[Frac],
    taken: &[Frac],
) -> usize {
    let count = |b: &Frac| {
        points
            .iter()
            .filter(|&&(px, py)| {
                let fx = (px - x.0) / (x.1 - x.0);
                let fy = (y.1 - py) / (y.1 - y.0);
                fx >= b.0 && fx <= b.2 && fy >= b.1 && fy <= b.3
            })
            .count()
    };
    let free: Vec<usize> = (0..boxes.len())
        .filter(|&i| !taken.iter().any(|t| overlap(t, &boxes[i])))
        .collect();
    let candidates = if free.is_empty() {
        (0..boxes.len()).collect()
    } else {
        free
    };
    candidates
        .into_iter()
        .min_by_key(|&i| count(&boxes[i]))
        .unwrap_or(0)
}

/// The parts of polyline `path` inside the window `x` × `y`, each a
/// polyline of its own (segments are cut where they cross the border).
pub(crate) fn clip(path: &[(f64, f64)], x: (f64, f64), y: (f64, f64)) -> Vec<Vec<(f64, f64)>> {
    let mut pieces: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    let inside = |p: (f64, f64)| p.0 >= x.0 && p.0 <= x.1 && p.1 >= y.0 && p.1 <= y.1;
    if let [only] = path {
        if inside(*only) {
            pieces.push(vec![*only]);
        }
        return pieces;
    }
    for w in path.windows(2) {
        let (a, b) = (w[0], w[1]);
        // Liang–Barsky: the parameter interval of the segment in the window.
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        let mut visible = true;
        for (p, q) in [
            (-dx, a.0 - x.0),
            (dx, x.1 - a.0),
            (-dy, a.1 - y.0),
            (dy, y.1 - a.1),
        ] {
            if p == 0.0 {
                if q < 0.0 {
                    visible = false;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
            }
        }
        if !visible || t0 > t1 {
            if !current.is_empty() {
                pieces.push(std::mem::take(&mut current));
            }
            continue;
        }
        let at = |t: f64| (a.0 + t * dx, a.1 + t * dy);
        if current.is_empty() || t0 > 0.0 {
            if !current.is_empty() {
                pieces.push(std::mem::take(&mut current));
            }
            current.push(at(t0));
        }
        current.push(at(t1));
        if t1 < 1.0 {
            pieces.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        pieces.push(current);
    }
    pieces
}

/// `[lo, hi]` widened by `pad` of its span on each side (or by ±`floor` if
/// the span is tiny).
pub(crate) fn padded(lo: f64, hi: f64, pad: f64, floor: f64) -> (f64, f64) {
    let span = (hi - lo).max(floor);
    let mid = 0.5 * (lo + hi);
    let half = 0.5 * span * (1.0 + 2.0 * pad);
    (mid - half, mid + half)
}

/// Smallest and largest finite value of `v` (`(0, 0)` if there is none).
pub(crate) fn extent(v: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v
        .into_iter()
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if lo > hi { (0.0, 0.0) } else { (lo, hi) }
}

/// A tick label for `v` with no trailing zeros and no `-0`.
pub(crate) fn tick(v: f64) -> String {
    if v == 0.0 || v.abs() < 1e-12 {
        return "0".into();
    }
    let s = format!("{:.6}", v);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.replace('-', "−")
}

/// A relative change as a signed percentage, e.g. `−20 %`, `+10 %`.
pub(crate) fn percent(change: f64) -> String {
    let p = change * 100.0;
    let s = if (p - p.round()).abs() < 1e-9 {
        format!("{:+}", p.round() as i64)
    } else {
        format!("{p:+.1}")
    };
    format!("{} %", s.replace('-', "−"))
}

/// `n` as a word up to twelve, in digits above.
pub(crate) fn count(n: usize) -> String {
    const W: [&str; 13] = [
        "no", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten",
        "eleven", "twelve",
    ];
    W.get(n).map_or_else(|| n.to_string(), |w| (*w).to_string())
}

/// A short number for captions: 3 significant digits, scientific below 1e-3.
pub(crate) fn short(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() < 1e-3 {
        let s = format!("{v:.2e}");
        s.replace('-', "−")
    } else {
        let d = (2 - v.abs().log10().floor() as i32).max(0) as usize;
        format!("{v:.d$}").replace('-', "−")
    }
}

/// Draws a dashed straight line from `a` to `b` in chart coordinates.
pub(crate) fn dashed<DB, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    a: (X::ValueType, Y::ValueType),
    b: (X::ValueType, Y::ValueType),
    style: ShapeStyle,
) -> Result<(), String>
where
    DB: DrawingBackend,
    X: plotters::coord::ranged1d::Ranged,
    Y: plotters::coord::ranged1d::Ranged,
    X::ValueType: Clone + 'static,
    Y::ValueType: Clone + 'static,
    (X::ValueType, Y::ValueType): Clone,
{
    chart
        .draw_series(DashedLineSeries::new(vec![a, b], 6, 4, style))
        .drawn()
        .map(|_| ())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_and_percentages_read_cleanly() {
        assert_eq!(tick(0.5), "0.5");
        assert_eq!(tick(-1.0), "−1");
        assert_eq!(tick(-0.0), "0");
        assert_eq!(percent(-0.2), "−20 %");
        assert_eq!(percent(0.1), "+10 %");
        assert_eq!(percent(0.0), "+0 %");
        assert_eq!(short(0.000484), "4.84e−4");
        assert_eq!(short(0.1149), "0.115");
        assert_eq!(short(1.0), "1.00");
        assert_eq!(count(5), "five");
        assert_eq!(count(10), "ten");
        assert_eq!(count(17), "17");
    }

    #[test]
    fn colours_diverge_around_nominal() {
        assert_eq!(change_colour(0.0, 0.2), RGBColor(0, 0, 0));
        let lo = change_colour(-0.2, 0.2);
        let hi = change_colour(0.2, 0.2);
        assert!(lo.2 > lo.0, "below nominal is blue");
        assert!(hi.0 > hi.2, "above nominal is red");
        assert_ne!(change_colour(-0.1, 0.2), lo);
    }

    #[test]
    fn the_emptiest_corner_avoids_the_data() {
        // Data along the diagonal from lower left to upper right.
        let pts: Vec<(f64, f64)> = (0..=100).map(|i| (i as f64, i as f64)).collect();
        let boxes = corners(0.3, 0.3);
        let i = emptiest(&pts, (0.0, 100.0), (0.0, 100.0), &boxes, &[]);
        assert!(i == 0 || i == 3, "upper left or lower right, got {i}");
        let j = emptiest(&pts, (0.0, 100.0), (0.0, 100.0), &boxes, &[boxes[i]]);
        assert!(j == 0 || j == 3);
        assert_ne!(i, j);
    }

    #[test]
    fn clipping_cuts_at_the_window() {
        let w = (0.0, 1.0);
        // Fully inside: unchanged.
        let p = vec![(0.1, 0.1), (0.5, 0.5), (0.9, 0.2)];
        assert_eq!(clip(&p, w, w), vec![p.clone()]);
        // Leaves through the top and comes back: two pieces, cut at y = 1.
        let p = vec![(0.0, 0.5), (0.5, 1.5), (1.0, 0.5)];
        let c = clip(&p, w, w);
        assert_eq!(c.len(), 2);
        assert!((c[0][1].1 - 1.0).abs() < 1e-12 && (c[0][1].0 - 0.25).abs() < 1e-12);
        assert!((c[1][0].1 - 1.0).abs() < 1e-12 && (c[1][0].0 - 0.75).abs() < 1e-12);
        // Entirely outside: nothing.
        assert!(clip(&[(2.0, 2.0), (3.0, 3.0)], w, w).is_empty());
    }

    #[test]
    fn padding_and_extent() {
        assert_eq!(extent([1.0, f64::NAN, -2.0, 3.0]), (-2.0, 3.0));
        assert_eq!(extent(Vec::<f64>::new()), (0.0, 0.0));
        let (a, b) = padded(0.0, 1.0, 0.1, 1e-9);
        assert!((a + 0.1).abs() < 1e-12 && (b - 1.1).abs() < 1e-12);
        let (a, b) = padded(1.0, 1.0, 0.0, 0.2);
        assert!((a - 0.9).abs() < 1e-12 && (b - 1.1).abs() < 1e-12);
    }
}
