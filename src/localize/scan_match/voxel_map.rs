//! The local map: a hash map of square voxels holding a few points each (KISS-ICP's map, in 2-D).
//!
//! Points are kept as measured (not voxel centres), so registration stays sub-voxel accurate; a
//! voxel takes at most `max_points` points, each at least `voxel / sqrt(max_points)` from the
//! others, so a wall seen a thousand times costs no more than one seen once.

use nalgebra::Vector2;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// A voxel's integer coordinates.
pub type VoxelKey = (i32, i32);

/// A map point: its voxel and its place in it (valid until the map next changes).
pub type PointId = (i32, i32, u32);

/// The map point nearest a query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nearest {
    pub id: PointId,
    pub point: Vector2<f64>,
    /// Squared distance from the query.
    pub d2: f64,
}

/// A fast hasher for small integer keys (the standard SipHash costs more than the search).
#[derive(Default, Clone, Copy)]
pub struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.write_u64(u64::from(*b));
        }
    }
    fn write_i32(&mut self, v: i32) {
        self.write_u64(v as u32 as u64);
    }
    fn write_u32(&mut self, v: u32) {
        self.write_u64(u64::from(v));
    }
    fn write_u64(&mut self, v: u64) {
        // Multiply-rotate mixing (as in FxHash): keys differ in low bits, spread them.
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x517c_c1b7_2722_0a95);
    }
}

/// A hash map on voxel keys (or other small integer keys) with [`KeyHasher`].
pub type KeyMap<V, K = VoxelKey> = HashMap<K, V, BuildHasherDefault<KeyHasher>>;

/// The voxel holding `p` at voxel size `size` (`None` for points too far out for an `i32` key).
pub fn voxel_key(p: &Vector2<f64>, size: f64) -> Option<VoxelKey> {
    let (x, y) = ((p.x / size).floor(), (p.y / size).floor());
    let lim = i32::MAX as f64 / 2.0;
    (x.abs() < lim && y.abs() < lim).then_some((x as i32, y as i32))
}

/// Keeps the first point of each voxel of size `size` from `points` (finite points only), in
/// order. `seen` is scratch space, reused between calls.
pub fn downsample(
    points: &[Vector2<f64>],
    size: f64,
    seen: &mut KeyMap<()>,
    out: &mut Vec<Vector2<f64>>,
) {
    seen.clear();
    out.clear();
    for p in points {
        if let Some(k) = voxel_key(p, size) {
            if seen.insert(k, ()).is_none() {
                out.push(*p);
            }
        }
    }
}

#[derive(Debug, Clone)]
pub struct VoxelMap {
    size: f64,
    max_points: usize,
    min_spacing2: f64,
    voxels: KeyMap<Vec<Vector2<f64>>>,
    points: usize,
}

impl VoxelMap {
    pub fn new(size: f64, max_points: usize) -> Self {
        let max_points = max_points.max(1);
        VoxelMap {
            size,
            max_points,
            min_spacing2: size * size / max_points as f64,
            voxels: KeyMap::default(),
            points: 0,
        }
    }

    pub fn clear(&mut self) {
        self.voxels.clear();
        self.points = 0;
    }

    pub fn is_empty(&self) -> bool {
        self.points == 0
    }

    pub fn len(&self) -> usize {
        self.points
    }

    pub fn voxel_size(&self) -> f64 {
        self.size
    }

    /// Adds world points (finite ones) where their voxel has room.
    pub fn insert(&mut self, points: impl IntoIterator<Item = Vector2<f64>>) {
        for p in points {
            let Some(k) = voxel_key(&p, self.size) else {
                continue;
            };
            let v = self.voxels.entry(k).or_default();
            if v.len() < self.max_points
                && v.iter()
                    .all(|q| (q - p).norm_squared() >= self.min_spacing2)
            {
                v.push(p);
                self.points += 1;
            }
        }
    }

    /// Drops the voxels whose first point is farther than `range` from `centre`.
    pub fn remove_far(&mut self, centre: Vector2<f64>, range: f64) {
        let r2 = range * range;
        let mut removed = 0;
        self.voxels.retain(|_, v| {
            let keep = v.first().is_some_and(|p| (p - centre).norm_squared() <= r2);
            if !keep {
                removed += v.len();
            }
            keep
        });
        self.points -= removed;
    }

    /// The voxel index ranges (x, y) of the voxels that can hold a point within `radius` of `q`:
    /// the square `q +- radius` covers 2x2 voxels for a radius under one voxel, not 3x3.
    fn span(&self, q: &Vector2<f64>, radius: f64) -> Option<((i32, i32), (i32, i32))> {
        let r = radius.max(0.0);
        let lo = voxel_key(&Vector2::new(q.x - r, q.y - r), self.size)?;
        let hi = voxel_key(&Vector2::new(q.x + r, q.y + r), self.size)?;
        Some(((lo.0, hi.0), (lo.1, hi.1)))
    }

    /// The map point nearest `q` within `radius`, with its squared distance.
    pub fn nearest(&self, q: &Vector2<f64>, radius: f64) -> Option<(Vector2<f64>, f64)> {
        self.nearest_point(q, radius).map(|n| (n.point, n.d2))
    }

    /// The map point nearest `q` within `radius`. `q`'s own voxel is searched first: the match
    /// usually lies in it, and the distance found there lets the search skip every other voxel
    /// whose square lies farther.
    pub fn nearest_point(&self, q: &Vector2<f64>, radius: f64) -> Option<Nearest> {
        let ((x0, x1), (y0, y1)) = self.span(q, radius)?;
        let own = voxel_key(q, self.size)?;
        let mut best: Option<Nearest> = None;
        let mut best_d2 = radius * radius;
        let mut search = |key: VoxelKey, best_d2: &mut f64| {
            if let Some(v) = self.voxels.get(&key) {
                for (i, p) in v.iter().enumerate() {
                    let d2 = (p - q).norm_squared();
                    if d2 <= *best_d2 {
                        *best_d2 = d2;
                        best = Some(Nearest {
                            id: (key.0, key.1, i as u32),
                            point: *p,
                            d2,
                        });
                    }
                }
            }
        };
        search(own, &mut best_d2);
        let gap = |v: f64, k: i32| {
            let (lo, hi) = (k as f64 * self.size, (k + 1) as f64 * self.size);
            (lo - v).max(v - hi).max(0.0)
        };
        for kx in x0..=x1 {
            let gx = gap(q.x, kx);
            if gx * gx > best_d2 {
                continue;
            }
            for ky in y0..=y1 {
                let gy = gap(q.y, ky);
                if (kx, ky) == own || gx * gx + gy * gy > best_d2 {
                    continue;
                }
                search((kx, ky), &mut best_d2);
            }
        }
        best
    }

    /// The map points within `radius` of `q` (into `out`, cleared first).
    pub fn within(&self, q: &Vector2<f64>, radius: f64, out: &mut Vec<Vector2<f64>>) {
        out.clear();
        let Some(((x0, x1), (y0, y1))) = self.span(q, radius) else {
            return;
        };
        let r2 = radius * radius;
        for kx in x0..=x1 {
            for ky in y0..=y1 {
                if let Some(v) = self.voxels.get(&(kx, ky)) {
                    out.extend(v.iter().filter(|p| (*p - q).norm_squared() <= r2));
                }
            }
        }
    }

    /// Every point in the map (for pictures and tests).
    pub fn points(&self) -> impl Iterator<Item = &Vector2<f64>> {
        self.voxels.values().flatten()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_voxel_holds_at_most_its_points_and_nearest_finds_the_closest() {
        let mut m = VoxelMap::new(0.1, 4);
        m.insert((0..100).map(|i| Vector2::new(0.001 * i as f64, 0.0)));
        // 0.1 m voxel, 4 points at least 0.05 m apart: two of the 100 points fit.
        assert_eq!(m.len(), 2);
        m.insert([Vector2::new(1.0, 1.0), Vector2::new(f64::NAN, 0.0)]);
        let (p, d2) = m.nearest(&Vector2::new(1.02, 1.01), 0.1).unwrap();
        assert_eq!(p, Vector2::new(1.0, 1.0));
        assert!((d2 - 0.0005).abs() < 1e-12);
        assert!(m.nearest(&Vector2::new(1.5, 1.5), 0.1).is_none());
        assert!(m.nearest(&Vector2::new(f64::NAN, 1.5), 0.1).is_none());
        m.remove_far(Vector2::new(1.0, 1.0), 0.5);
        assert_eq!(m.len(), 1);
    }

    #[test]
    fn nearest_and_within_agree_with_a_brute_force_search() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut m = VoxelMap::new(0.1, 20);
        m.insert(
            (0..2000)
                .map(|_| Vector2::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))),
        );
        let all: Vec<Vector2<f64>> = m.points().copied().collect();
        let mut got = Vec::new();
        for _ in 0..2000 {
            let q = Vector2::new(rng.random_range(-1.3..1.3), rng.random_range(-1.3..1.3));
            let r = rng.random_range(0.0..0.35);
            let brute = all
                .iter()
                .map(|p| (p, (p - q).norm_squared()))
                .filter(|(_, d2)| *d2 <= r * r)
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(_, d2)| d2);
            let found = m.nearest_point(&q, r);
            assert_eq!(found.map(|n| n.d2), brute, "q {q:?} r {r}");
            if let Some(n) = found {
                let (kx, ky, i) = n.id;
                assert_eq!(m.voxels[&(kx, ky)][i as usize], n.point);
            }
            m.within(&q, r, &mut got);
            let mut want: Vec<_> = all
                .iter()
                .filter(|p| (*p - q).norm_squared() <= r * r)
                .collect();
            assert_eq!(got.len(), want.len(), "q {q:?} r {r}");
            want.sort_by(|a, b| a.x.total_cmp(&b.x));
            got.sort_by(|a, b| a.x.total_cmp(&b.x));
            assert!(got.iter().zip(want).all(|(a, b)| a == b));
        }
    }

    #[test]
    fn downsampling_keeps_one_point_a_voxel_and_skips_non_finite() {
        let pts = [
            Vector2::new(0.01, 0.01),
            Vector2::new(0.02, 0.02),
            Vector2::new(f64::INFINITY, 0.0),
            Vector2::new(0.31, 0.0),
        ];
        let (mut seen, mut out) = (KeyMap::default(), Vec::new());
        downsample(&pts, 0.1, &mut seen, &mut out);
        assert_eq!(out, vec![pts[0], pts[3]]);
    }
}
