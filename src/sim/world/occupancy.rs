//! The true occupancy grid of a world: which floor cells a solid occupies within a height band.
//!
//! # Text format (`.occ`)
//! ```text
//! # rollator occupancy truth v1
//! # origin_x origin_y cell_m width height
//! -0.15 -1.2 0.05 4 3
//! 0110
//! 0000
//! 1111
//! ```
//! Lines starting with `#` are comments. The first other line holds the world coordinates of
//! the lower-left (south-west) corner of the grid, the cell size in metres and the number of
//! columns and rows. Then come `height` rows of `width` characters, `1` occupied and `0` free,
//! **the northernmost row (largest y) first**, so the file reads like the map it is (and like
//! the PNG). Column 0 is the westernmost (smallest x).

use super::geom::Rect2;
use super::World;
use nalgebra::Vector2;
use std::path::Path;

/// Default cell size of the true occupancy grid (the thesis's map uses 50 mm cells).
pub const DEFAULT_CELL_M: f64 = 0.05;
/// Default height band: the walker's obstacle band.
pub const DEFAULT_BAND: (f64, f64) = (0.05, 2.0);

#[derive(Debug, thiserror::Error)]
pub enum OccupancyError {
    #[error("{file}: {message}")]
    Io { file: String, message: String },
    #[error("{file}:{line}: {message}")]
    Format {
        file: String,
        line: usize,
        message: String,
    },
    #[error("invalid occupancy request: {0}")]
    Invalid(String),
}

/// A boolean grid over the floor plan. Cell `(ix, iy)` covers
/// `[origin.x + ix * cell_m, origin.x + (ix + 1) * cell_m) x [origin.y + iy * cell_m, ...)`
/// and is stored at `cells[iy * width + ix]` (row 0 is the southernmost).
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyTruth {
    pub origin: Vector2<f64>,
    pub cell_m: f64,
    pub width: usize,
    pub height: usize,
    pub cells: Vec<bool>,
}

impl World {
    /// Rasterises every solid whose height range overlaps `band` (`(z_lo, z_hi)`): a cell is
    /// occupied when a solid's footprint overlaps its square (touching an edge does not count).
    /// The grid covers the world's bounds plus one cell, aligned to multiples of `cell_m`.
    pub fn occupancy(
        &self,
        cell_m: f64,
        band: (f64, f64),
    ) -> Result<OccupancyTruth, OccupancyError> {
        if !(cell_m.is_finite() && cell_m >= 0.001) {
            return Err(OccupancyError::Invalid(format!(
                "cell size must be at least 1 mm, found {cell_m}"
            )));
        }
        if !(band.0.is_finite() && band.1.is_finite() && band.1 > band.0) {
            return Err(OccupancyError::Invalid(format!(
                "the height band needs z_lo < z_hi, found {band:?}"
            )));
        }
        let b = self.bounds();
        let ox = (b.min.x / cell_m).floor() * cell_m - cell_m;
        let oy = (b.min.y / cell_m).floor() * cell_m - cell_m;
        let width = ((b.max.x - ox) / cell_m).ceil() as usize + 1;
        let height = ((b.max.y - oy) / cell_m).ceil() as usize + 1;
        if (width as f64) * (height as f64) > 2.0e8 {
            return Err(OccupancyError::Invalid(format!(
                "{width} x {height} cells is too many; use larger cells"
            )));
        }
        let mut cells = vec![false; width * height];
        for s in self.solids() {
            if !(s.z_min < band.1 && s.z_max > band.0) {
                continue;
            }
            let (x0, y0, x1, y1) = s.footprint.aabb();
            let ix0 = (((x0 - ox) / cell_m).floor().max(0.0) as usize).min(width - 1);
            let ix1 = (((x1 - ox) / cell_m).floor().max(0.0) as usize).min(width - 1);
            let iy0 = (((y0 - oy) / cell_m).floor().max(0.0) as usize).min(height - 1);
            let iy1 = (((y1 - oy) / cell_m).floor().max(0.0) as usize).min(height - 1);
            for iy in iy0..=iy1 {
                for ix in ix0..=ix1 {
                    let c = Rect2::new(
                        ox + (ix as f64 + 0.5) * cell_m,
                        oy + (iy as f64 + 0.5) * cell_m,
                        0.5 * cell_m,
                        0.5 * cell_m,
                        0.0,
                    );
                    // Ignore slivers below a micrometre (solids that end on a cell edge).
                    if matches!(c.penetration(&s.footprint), Some((d, _)) if d > 1e-6) {
                        cells[iy * width + ix] = true;
                    }
                }
            }
        }
        Ok(OccupancyTruth {
            origin: Vector2::new(ox, oy),
            cell_m,
            width,
            height,
            cells,
        })
    }
}

impl OccupancyTruth {
    /// The cell holding the world point, if inside the grid.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let fx = ((x - self.origin.x) / self.cell_m).floor();
        let fy = ((y - self.origin.y) / self.cell_m).floor();
        if fx >= 0.0 && fy >= 0.0 && (fx as usize) < self.width && (fy as usize) < self.height {
            Some((fx as usize, fy as usize))
        } else {
            None
        }
    }

    /// Whether the cell holding the world point is occupied (`false` outside the grid).
    pub fn is_occupied(&self, x: f64, y: f64) -> bool {
        self.cell_of(x, y)
            .is_some_and(|(ix, iy)| self.cells[iy * self.width + ix])
    }

    /// The centre of cell `(ix, iy)`.
    pub fn cell_centre(&self, ix: usize, iy: usize) -> Vector2<f64> {
        self.origin + Vector2::new(ix as f64 + 0.5, iy as f64 + 0.5) * self.cell_m
    }

    /// The centres of the occupied cells, for drawing.
    pub fn occupied_centres(&self) -> Vec<(f64, f64)> {
        let mut out = Vec::new();
        for iy in 0..self.height {
            for ix in 0..self.width {
                if self.cells[iy * self.width + ix] {
                    let c = self.cell_centre(ix, iy);
                    out.push((c.x, c.y));
                }
            }
        }
        out
    }

    pub fn occupied_count(&self) -> usize {
        self.cells.iter().filter(|&&c| c).count()
    }

    /// The text format described in the module documentation.
    pub fn to_text(&self) -> String {
        let mut s = String::with_capacity((self.width + 1) * self.height + 100);
        s.push_str("# rollator occupancy truth v1\n# origin_x origin_y cell_m width height\n");
        s.push_str(&format!(
            "{} {} {} {} {}\n",
            self.origin.x, self.origin.y, self.cell_m, self.width, self.height
        ));
        for iy in (0..self.height).rev() {
            for ix in 0..self.width {
                s.push(if self.cells[iy * self.width + ix] {
                    '1'
                } else {
                    '0'
                });
            }
            s.push('\n');
        }
        s
    }

    /// Reads the text format; `file` names the source in errors.
    pub fn parse(file: &str, text: &str) -> Result<OccupancyTruth, OccupancyError> {
        let err = |line: usize, message: String| OccupancyError::Format {
            file: file.to_string(),
            line,
            message,
        };
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let (hl, header) = lines.next().ok_or_else(|| {
            err(
                1,
                "no header line `origin_x origin_y cell_m width height`".into(),
            )
        })?;
        let f: Vec<&str> = header.split_whitespace().collect();
        if f.len() != 5 {
            return Err(err(
                hl,
                format!(
                    "the header needs 5 fields `origin_x origin_y cell_m width height`, found {}",
                    f.len()
                ),
            ));
        }
        let num = |k: usize, what: &str| -> Result<f64, OccupancyError> {
            f[k].parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| err(hl, format!("{what} `{}` is not a finite number", f[k])))
        };
        let (ox, oy, cell_m) = (num(0, "origin_x")?, num(1, "origin_y")?, num(2, "cell_m")?);
        if cell_m <= 0.0 {
            return Err(err(hl, format!("cell_m must be positive, found {cell_m}")));
        }
        let count = |k: usize, what: &str| -> Result<usize, OccupancyError> {
            f[k].parse::<usize>()
                .ok()
                .filter(|&v| v > 0 && v <= 1_000_000)
                .ok_or_else(|| {
                    err(
                        hl,
                        format!("{what} `{}` is not a count in 1..=1000000", f[k]),
                    )
                })
        };
        let (width, height) = (count(3, "width")?, count(4, "height")?);
        if width * height > 200_000_000 {
            return Err(err(hl, format!("{width} x {height} cells is too many")));
        }
        let mut cells = vec![false; width * height];
        let mut row = 0;
        for (ln, l) in lines {
            if row == height {
                return Err(err(
                    ln,
                    format!("more than the {height} rows the header announces"),
                ));
            }
            if l.len() != width {
                return Err(err(
                    ln,
                    format!("a row needs {width} cells, found {}", l.len()),
                ));
            }
            let iy = height - 1 - row;
            for (ix, ch) in l.bytes().enumerate() {
                cells[iy * width + ix] = match ch {
                    b'1' => true,
                    b'0' => false,
                    other => {
                        return Err(err(
                            ln,
                            format!("cells are `0` or `1`, found `{}`", other as char),
                        ))
                    }
                };
            }
            row += 1;
        }
        if row != height {
            return Err(err(
                text.lines().count().max(1),
                format!("the header announces {height} rows, found {row}"),
            ));
        }
        Ok(OccupancyTruth {
            origin: Vector2::new(ox, oy),
            cell_m,
            width,
            height,
            cells,
        })
    }

    pub fn write_text(&self, path: &Path) -> Result<(), OccupancyError> {
        std::fs::write(path, self.to_text()).map_err(|e| io_err(path, e))
    }

    pub fn read_text(path: &Path) -> Result<OccupancyTruth, OccupancyError> {
        let text = std::fs::read_to_string(path).map_err(|e| io_err(path, e))?;
        OccupancyTruth::parse(&path.display().to_string(), &text)
    }

    /// An 8-bit grey PNG, occupied black and free white, north (+y) up, `scale` pixels per cell.
    pub fn write_png(&self, path: &Path, scale: usize) -> Result<(), OccupancyError> {
        let scale = scale.clamp(1, 64);
        let (w, h) = (self.width * scale, self.height * scale);
        let mut img = vec![255u8; w * h];
        for py in 0..h {
            let iy = self.height - 1 - py / scale;
            for px in 0..w {
                if self.cells[iy * self.width + px / scale] {
                    img[py * w + px] = 0;
                }
            }
        }
        write_png_bytes(path, w as u32, h as u32, png::ColorType::Grayscale, &img)
    }

    /// The Euclidean distance transform of the grid (exact, between cell centres).
    pub fn distance_field(&self) -> DistanceField {
        DistanceField::new(self)
    }
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> OccupancyError {
    OccupancyError::Io {
        file: path.display().to_string(),
        message: e.to_string(),
    }
}

pub(crate) fn write_png_bytes(
    path: &Path,
    w: u32,
    h: u32,
    color: png::ColorType,
    data: &[u8],
) -> Result<(), OccupancyError> {
    let f = std::fs::File::create(path).map_err(|e| io_err(path, e))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(f), w, h);
    enc.set_color(color);
    enc.set_depth(png::BitDepth::Eight);
    let mut wr = enc.write_header().map_err(|e| io_err(path, e))?;
    wr.write_image_data(data).map_err(|e| io_err(path, e))?;
    wr.finish().map_err(|e| io_err(path, e))
}

/// Distance from every cell to the nearest occupied cell (centre to centre), metres.
#[derive(Debug, Clone, PartialEq)]
pub struct DistanceField {
    pub origin: Vector2<f64>,
    pub cell_m: f64,
    pub width: usize,
    pub height: usize,
    /// Metres, row-major like [`OccupancyTruth::cells`]; infinite when nothing is occupied.
    pub distances: Vec<f64>,
}

/// Felzenszwalb & Huttenlocher's 1-D squared distance transform of `f` into `d`.
fn edt_1d(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    if !f.iter().any(|x| x.is_finite()) {
        d.iter_mut().for_each(|x| *x = f64::INFINITY);
        return;
    }
    // Start from the first finite sample.
    let first = f.iter().position(|x| x.is_finite()).unwrap_or(0);
    v[0] = first;
    for q in first + 1..n {
        if !f[q].is_finite() {
            continue;
        }
        loop {
            let p = v[k];
            let s =
                ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q as f64 - p as f64));
            if s <= z[k] {
                if k == 0 {
                    v[0] = q;
                    z[0] = f64::NEG_INFINITY;
                    z[1] = f64::INFINITY;
                    break;
                }
                k -= 1;
                continue;
            }
            k += 1;
            v[k] = q;
            z[k] = s;
            z[k + 1] = f64::INFINITY;
            break;
        }
    }
    k = 0;
    for (q, out) in d.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        let dq = q as f64 - p as f64;
        *out = dq * dq + f[p];
    }
}

impl DistanceField {
    pub fn new(occ: &OccupancyTruth) -> DistanceField {
        let (w, h) = (occ.width, occ.height);
        let mut g: Vec<f64> = occ
            .cells
            .iter()
            .map(|&c| if c { 0.0 } else { f64::INFINITY })
            .collect();
        let n = w.max(h);
        let (mut f, mut d) = (vec![0.0; n], vec![0.0; n]);
        let (mut v, mut z) = (vec![0usize; n], vec![0.0; n + 1]);
        for iy in 0..h {
            f[..w].copy_from_slice(&g[iy * w..(iy + 1) * w]);
            edt_1d(&f[..w], &mut d[..w], &mut v, &mut z);
            g[iy * w..(iy + 1) * w].copy_from_slice(&d[..w]);
        }
        for ix in 0..w {
            for iy in 0..h {
                f[iy] = g[iy * w + ix];
            }
            edt_1d(&f[..h], &mut d[..h], &mut v, &mut z);
            for iy in 0..h {
                g[iy * w + ix] = d[iy];
            }
        }
        DistanceField {
            origin: occ.origin,
            cell_m: occ.cell_m,
            width: w,
            height: h,
            distances: g.into_iter().map(|s| s.sqrt() * occ.cell_m).collect(),
        }
    }

    /// Distance from the cell holding `(x, y)` to the nearest occupied cell, metres (0 in an
    /// occupied cell). `None` outside the grid or when no cell is occupied.
    pub fn distance_to_nearest_occupied(&self, x: f64, y: f64) -> Option<f64> {
        let fx = ((x - self.origin.x) / self.cell_m).floor();
        let fy = ((y - self.origin.y) / self.cell_m).floor();
        if !(fx >= 0.0 && fy >= 0.0 && (fx as usize) < self.width && (fy as usize) < self.height) {
            return None;
        }
        let d = self.distances[fy as usize * self.width + fx as usize];
        d.is_finite().then_some(d)
    }
}
