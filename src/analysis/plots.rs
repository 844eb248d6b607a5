//! Figures as PNG and SVG (plotters), drawn with the DejaVu Sans font shipped in `assets/`, so a
//! user's machine needs no fontconfig or freetype. Pure drawing: data in, files out.

use std::path::Path;

use plotters::prelude::*;

static FONT: &[u8] = include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/DejaVuSans.ttf"));

/// One curve of a chart.
#[derive(Clone, Debug)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    /// Drawn thinner and lighter — e.g. the "before" of a before/after pair.
    pub light: bool,
    /// Drawn as unconnected dots (a scatter, e.g. a Pareto plot) instead of a line.
    pub marker: bool,
    /// Curves with the same group share a colour (a run's before and after).
    pub group: usize,
}

/// A line chart: axes labels, curves, and whether x is shown on a log scale (the points' x are
/// then the values themselves; they are drawn at log10 x).
#[derive(Clone, Debug)]
pub struct Chart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub log_x: bool,
    pub series: Vec<Series>,
}

const PALETTE: [RGBColor; 13] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
    RGBColor(188, 189, 34),
    RGBColor(127, 127, 127),
    RGBColor(0, 0, 0),
    RGBColor(102, 102, 0),
    RGBColor(0, 76, 153),
];

/// Three significant digits without an exponent (log-axis labels).
fn significant(v: f64) -> String {
    let digits = (2 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.digits$}")
}

/// Axis labels: no decimals from 100 up, two from 1 up, three below.
fn plain(v: f64) -> String {
    let digits = if v.abs() >= 100.0 {
        0
    } else if v.abs() >= 1.0 {
        2
    } else {
        3
    };
    format!("{v:.digits$}")
}

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid TrueType font shipped with the source; failure is a build defect.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Writes `stem.png` and `stem.svg`.
pub fn write(chart: &Chart, stem: &Path) -> Result<(), String> {
    register_font();
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    draw(chart, BitMapBackend::new(&png, (900, 560)).into_drawing_area())
        .map_err(|e| format!("{}: {e}", png.display()))?;
    draw(chart, SVGBackend::new(&svg, (900, 560)).into_drawing_area()).map_err(|e| format!("{}: {e}", svg.display()))
}

fn bounds(chart: &Chart) -> ((f64, f64), (f64, f64)) {
    let tx = |x: f64| if chart.log_x { x.log10() } else { x };
    let pts = chart.series.iter().flat_map(|s| s.points.iter()).filter(|(x, y)| x.is_finite() && y.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in pts {
        if chart.log_x && x <= 0.0 {
            continue;
        }
        x0 = x0.min(tx(x));
        x1 = x1.max(tx(x));
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !x0.is_finite() {
        return ((0.0, 1.0), (0.0, 1.0));
    }
    let pad = |a: f64, b: f64| {
        let d = if b > a { 0.04 * (b - a) } else { 0.5 * a.abs().max(1e-12) };
        (a - d, b + d)
    };
    (pad(x0, x1), pad(y0, y1))
}

fn draw<DB: DrawingBackend>(chart: &Chart, root: DrawingArea<DB, plotters::coord::Shift>) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let ((x0, x1), (y0, y1)) = bounds(chart);
    let mut c = ChartBuilder::on(&root)
        .caption(&chart.title, ("sans-serif", 24))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(78)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e)?;
    let log_x = chart.log_x;
    let x_fmt = move |v: &f64| if log_x { significant(10f64.powf(*v)) } else { plain(*v) };
    c.configure_mesh()
        .x_desc(&chart.x_label)
        .y_desc(&chart.y_label)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&|v| plain(*v))
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(e)?;
    for s in &chart.series {
        let color = PALETTE[s.group % PALETTE.len()];
        let style = if s.light { color.mix(0.55).stroke_width(1) } else { color.stroke_width(2) };
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .filter(|(x, y)| x.is_finite() && y.is_finite() && (!log_x || *x > 0.0))
            .map(|&(x, y)| (if log_x { x.log10() } else { x }, y))
            .collect();
        if s.marker {
            let dot = color.filled();
            c.draw_series(pts.into_iter().map(|p| Circle::new(p, 6, dot)))
                .map_err(e)?
                .label(&s.name)
                .legend(move |(x, y)| Circle::new((x + 11, y), 6, dot));
        } else {
            c.draw_series(LineSeries::new(pts, style))
                .map_err(e)?
                .label(&s.name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], style));
        }
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font(("sans-serif", 14))
        // Scatter charts (Pareto plots): cheap and accurate is the lower left, rarely populated.
        .position(if chart.series.iter().any(|s| s.marker) {
            SeriesLabelPosition::LowerLeft
        } else {
            SeriesLabelPosition::UpperLeft
        })
        .draw()
        .map_err(e)?;
    root.present().map_err(e)
}

/// What a shape of a picture stands for; the colours live here.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ink {
    /// An original grain.
    Grain,
    /// A fragment (generation ≥ 1).
    Fragment,
    /// A breakage candidate (A_f above the threshold).
    Candidate,
    /// The particle a picture is about.
    Highlight,
    /// A force-chain link.
    Chain,
    /// A contact force line outside the chains.
    Force,
    /// Curve colour `k` of the palette.
    Series(usize),
}

impl Ink {
    fn color(self) -> RGBAColor {
        match self {
            Ink::Grain => RGBColor(214, 214, 214).to_rgba(),
            Ink::Fragment => RGBColor(255, 170, 90).to_rgba(),
            Ink::Candidate => RGBColor(120, 170, 230).to_rgba(),
            Ink::Highlight => RGBColor(214, 39, 40).to_rgba(),
            Ink::Chain => RGBColor(150, 20, 20).to_rgba(),
            Ink::Force => RGBColor(40, 40, 40).mix(0.8),
            Ink::Series(k) => PALETTE[k % PALETTE.len()].to_rgba(),
        }
    }
}

/// A disc in data coordinates; `outline` draws the rim only.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Disc {
    pub x: f64,
    pub y: f64,
    pub r: f64,
    pub ink: Ink,
    pub outline: bool,
}

/// A segment in data coordinates with its width in pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Line {
    pub a: (f64, f64),
    pub b: (f64, f64),
    pub width_px: u32,
    pub ink: Ink,
}

/// A drawing in data coordinates at equal scale on both axes (a specimen snapshot, a rose).
#[derive(Clone, Debug, Default)]
pub struct Picture {
    pub title: String,
    pub discs: Vec<Disc>,
    pub lines: Vec<Line>,
    /// Filled polygons (rose wedges), drawn first.
    pub polygons: Vec<(Vec<(f64, f64)>, Ink)>,
    pub legend: Vec<(String, Ink)>,
    /// Image width; the height follows the data's aspect.
    pub width_px: u32,
}

/// Writes `stem.png` and `stem.svg` of a picture.
pub fn write_picture(p: &Picture, stem: &Path) -> Result<(), String> {
    register_font();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    let mut grow = |x: f64, y: f64, r: f64| {
        if x.is_finite() && y.is_finite() {
            x0 = x0.min(x - r);
            x1 = x1.max(x + r);
            y0 = y0.min(y - r);
            y1 = y1.max(y + r);
        }
    };
    p.discs.iter().for_each(|d| grow(d.x, d.y, d.r));
    p.lines.iter().for_each(|l| {
        grow(l.a.0, l.a.1, 0.0);
        grow(l.b.0, l.b.1, 0.0);
    });
    p.polygons.iter().flat_map(|(v, _)| v).for_each(|&(x, y)| grow(x, y, 0.0));
    if !(x1 > x0 && y1 > y0) {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let width = p.width_px.max(200);
    let (margin, top) = (20.0, 44.0 + 20.0 * p.legend.len().min(1) as f64);
    let scale = (width as f64 - 2.0 * margin) / (x1 - x0);
    let height = ((y1 - y0) * scale + margin + top).ceil().min(8000.0) as u32;
    let map = move |x: f64, y: f64| ((margin + (x - x0) * scale) as i32, (top + (y1 - y) * scale) as i32);
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    paint(p, BitMapBackend::new(&png, (width, height)).into_drawing_area(), &map, scale)
        .map_err(|e| format!("{}: {e}", png.display()))?;
    paint(p, SVGBackend::new(&svg, (width, height)).into_drawing_area(), &map, scale)
        .map_err(|e| format!("{}: {e}", svg.display()))
}

fn paint<DB: DrawingBackend>(
    p: &Picture,
    root: DrawingArea<DB, plotters::coord::Shift>,
    map: &dyn Fn(f64, f64) -> (i32, i32),
    scale: f64,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    for (pts, ink) in &p.polygons {
        let v: Vec<_> = pts.iter().map(|&(x, y)| map(x, y)).collect();
        root.draw(&Polygon::new(v, ink.color().mix(0.45).filled())).map_err(e)?;
    }
    for d in &p.discs {
        let r = ((d.r * scale).round() as i32).max(1);
        let style = if d.outline { d.ink.color().stroke_width(2) } else { d.ink.color().filled() };
        root.draw(&Circle::new(map(d.x, d.y), r, style)).map_err(e)?;
        if !d.outline && r >= 3 {
            root.draw(&Circle::new(map(d.x, d.y), r, RGBColor(120, 120, 120).stroke_width(1))).map_err(e)?;
        }
    }
    for l in &p.lines {
        root.draw(&PathElement::new(
            vec![map(l.a.0, l.a.1), map(l.b.0, l.b.1)],
            l.ink.color().stroke_width(l.width_px),
        ))
        .map_err(e)?;
    }
    root.draw(&Text::new(p.title.clone(), (20, 10), ("sans-serif", 20).into_font())).map_err(e)?;
    let mut x = 20;
    for (name, ink) in &p.legend {
        root.draw(&Rectangle::new([(x, 38), (x + 14, 52)], ink.color().filled())).map_err(e)?;
        root.draw(&Text::new(name.clone(), (x + 20, 37), ("sans-serif", 14).into_font())).map_err(e)?;
        x += 28 + 8 * name.chars().count() as i32;
    }
    root.present().map_err(e)
}
