//! Point-to-point ICP (Besl & McKay 1992) with a Geman-McClure kernel, in 2-D, and the match's
//! quality.
//!
//! The pose is perturbed about the walker's own position in world axes: a step `(dx, dy, dphi)`
//! moves the walker by `(dx, dy)` and turns it by `dphi` in place, so the Hessian's blocks do not
//! depend on how far the walker is from the world origin.
//!
//! Point-to-point residuals constrain translation equally in every direction whatever the scene
//! (their Jacobian is the identity), so their Hessian cannot tell a corridor from a room. The
//! quality is therefore measured with the map's local normals: each inlier's residual projected
//! on the normal of the map points around its match (point-to-line, Censi 2007), whose Hessian
//! has no information along a straight wall.

use super::voxel_map::{KeyMap, PointId, VoxelMap};
use crate::geometry::Pose2;
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

/// Scale of the heading axis when comparing directions of the Hessian: a radian counts as a
/// metre at this distance (the scene's typical range).
pub const HEADING_SCALE_M: f64 = 1.0;

/// What one registration found.
#[derive(Debug, Clone, Copy)]
pub struct IcpResult {
    pub pose: Pose2,
    pub iterations: u32,
    pub converged: bool,
}

/// The Geman-McClure weight of a residual of squared norm `r2` at scale `kernel`.
fn weight(r2: f64, kernel: f64) -> f64 {
    let k2 = kernel * kernel;
    let d = k2 + r2;
    k2 * k2 / (d * d)
}

/// Iterates from `initial`: correspondences within `threshold`, weighted least squares, until the
/// step is below `tolerance` (metres, heading at [`HEADING_SCALE_M`]) or `max_iterations`.
/// `None` when fewer than three correspondences remain or the system is singular.
pub fn register(
    map: &VoxelMap,
    source: &[Vector2<f64>],
    initial: Pose2,
    threshold: f64,
    kernel: f64,
    max_iterations: u32,
    tolerance: f64,
) -> Option<IcpResult> {
    let mut pose = initial;
    for it in 1..=max_iterations.max(1) {
        let (s, c) = pose.heading.sin_cos();
        let (mut h, mut b) = (Matrix3::<f64>::zeros(), Vector3::<f64>::zeros());
        let mut n = 0usize;
        for p in source {
            let d = Vector2::new(c * p.x - s * p.y, s * p.x + c * p.y);
            let q = pose.translation() + d;
            let Some((m, r2)) = map.nearest(&q, threshold) else {
                continue;
            };
            let r = q - m;
            let w = weight(r2, kernel);
            // J = [[1, 0, -d.y], [0, 1, d.x]].
            let (jx, jy) = (Vector3::new(1.0, 0.0, -d.y), Vector3::new(0.0, 1.0, d.x));
            h += w * (jx * jx.transpose() + jy * jy.transpose());
            b += w * (jx * r.x + jy * r.y);
            n += 1;
        }
        if n < 3 {
            return None;
        }
        let step = h.cholesky()?.solve(&(-b));
        if !step.iter().all(|v| v.is_finite()) {
            return None;
        }
        pose = Pose2::new(pose.x + step.x, pose.y + step.y, pose.heading + step.z);
        let size = (step.x * step.x + step.y * step.y).sqrt() + (step.z * HEADING_SCALE_M).abs();
        if size < tolerance {
            return Some(IcpResult {
                pose,
                iterations: it,
                converged: true,
            });
        }
    }
    Some(IcpResult {
        pose,
        iterations: max_iterations.max(1),
        converged: false,
    })
}

/// The point-to-line information of a registered scan.
#[derive(Debug, Clone, Copy)]
pub struct LineFit {
    pub inliers: usize,
    /// Root mean square of the inliers' point-to-point residuals.
    pub rms_m: f64,
    /// Weighted mean square of the residuals along the normals (per point).
    pub normal_var: f64,
    /// Sum of the inliers' weights (inliers with a normal).
    pub weight: f64,
    /// `sum w (n^T J)^T (n^T J)` about the walker's position, world axes.
    pub hessian: Matrix3<f64>,
    /// `sum w (n^T J)^T e`, the gradient of the point-to-line cost.
    pub gradient: Vector3<f64>,
}

/// The normals of map points, each computed once until the map changes: a frame's polishing
/// steps match mostly the same map points again.
#[derive(Debug, Clone, Default)]
pub struct NormalCache {
    normals: KeyMap<Option<Vector2<f64>>, PointId>,
    scratch: Vec<Vector2<f64>>,
}

impl NormalCache {
    /// Forgets every normal: call whenever the map changes.
    pub fn clear(&mut self) {
        self.normals.clear();
    }

    /// The normal of the map points within `radius` of map point `id` at `point` (`None` where
    /// they do not form a line). `radius` must be the same until the next [`NormalCache::clear`].
    fn normal(
        &mut self,
        map: &VoxelMap,
        id: PointId,
        point: &Vector2<f64>,
        radius: f64,
    ) -> Option<Vector2<f64>> {
        let scratch = &mut self.scratch;
        *self.normals.entry(id).or_insert_with(|| {
            map.within(point, radius, scratch);
            line_normal(scratch)
        })
    }
}

/// Fits the scan at `pose`: inliers within `threshold`, each with the normal of the map points
/// within `normal_radius` of its match (skipped where those do not form a line).
pub fn line_fit(
    map: &VoxelMap,
    source: &[Vector2<f64>],
    pose: &Pose2,
    threshold: f64,
    kernel: f64,
    normal_radius: f64,
    normals: &mut NormalCache,
) -> LineFit {
    let (s, c) = pose.heading.sin_cos();
    let mut fit = LineFit {
        inliers: 0,
        rms_m: 0.0,
        normal_var: 0.0,
        weight: 0.0,
        hessian: Matrix3::zeros(),
        gradient: Vector3::zeros(),
    };
    let mut sum_r2 = 0.0;
    let mut sum_we2 = 0.0;
    for p in source {
        let d = Vector2::new(c * p.x - s * p.y, s * p.x + c * p.y);
        let q = pose.translation() + d;
        let Some(near) = map.nearest_point(&q, threshold) else {
            continue;
        };
        let m = near.point;
        fit.inliers += 1;
        sum_r2 += near.d2;
        let Some(n) = normals.normal(map, near.id, &m, normal_radius) else {
            continue;
        };
        let e = n.dot(&(q - m));
        let w = weight(e * e, kernel);
        let j = Vector3::new(n.x, n.y, n.y * d.x - n.x * d.y);
        fit.hessian += w * j * j.transpose();
        fit.gradient += w * e * j;
        fit.weight += w;
        sum_we2 += w * e * e;
    }
    if fit.inliers > 0 {
        fit.rms_m = (sum_r2 / fit.inliers as f64).sqrt();
    }
    if fit.weight > 0.0 {
        fit.normal_var = sum_we2 / fit.weight;
    }
    fit
}

/// A Gauss-Newton step of the point-to-line cost, in the directions whose information per unit
/// weight (heading at [`HEADING_SCALE_M`]) is at least `min_eigenvalue` only; zero elsewhere.
pub fn constrained_step(fit: &LineFit, min_eigenvalue: f64) -> Option<Vector3<f64>> {
    if fit.weight.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let d = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 1.0 / HEADING_SCALE_M));
    let h = d * fit.hessian * d;
    let b = d * fit.gradient;
    if !(h.iter().all(|v| v.is_finite()) && b.iter().all(|v| v.is_finite())) {
        return None;
    }
    let e = h.symmetric_eigen();
    let mut step = Vector3::zeros();
    for k in 0..3 {
        let l = e.eigenvalues[k];
        if l / fit.weight >= min_eigenvalue && l > 0.0 {
            let u = e.eigenvectors.column(k);
            step -= (u.dot(&b) / l) * u;
        }
    }
    let step = d * step;
    step.iter().all(|v| v.is_finite()).then_some(step)
}

/// The unit normal of points lying along a line: at least three, spread clearly more along one
/// direction than across it.
fn line_normal(points: &[Vector2<f64>]) -> Option<Vector2<f64>> {
    if points.len() < 3 {
        return None;
    }
    let mean = points.iter().sum::<Vector2<f64>>() / points.len() as f64;
    let mut cov = Matrix2::zeros();
    for p in points {
        let d = p - mean;
        cov += d * d.transpose();
    }
    let e = cov.symmetric_eigen();
    let (lo, hi) = if e.eigenvalues[0] <= e.eigenvalues[1] {
        (0, 1)
    } else {
        (1, 0)
    };
    if e.eigenvalues[hi].partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
        || e.eigenvalues[lo] > 0.1 * e.eigenvalues[hi]
    {
        return None;
    }
    let n: Vector2<f64> = e.eigenvectors.column(lo).into();
    let norm = n.norm();
    (norm > 0.0 && norm.is_finite()).then(|| n / norm)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_on_a_line_have_its_normal_and_a_blob_has_none() {
        let line: Vec<_> = (0..10)
            .map(|i| Vector2::new(0.1 * i as f64, 0.5 + 0.001 * (i % 2) as f64))
            .collect();
        let n = line_normal(&line).unwrap();
        assert!(n.x.abs() < 0.01 && (n.y.abs() - 1.0).abs() < 1e-4, "{n}");
        let blob = [
            Vector2::new(0.0, 0.0),
            Vector2::new(0.1, 0.0),
            Vector2::new(0.0, 0.1),
            Vector2::new(0.1, 0.1),
        ];
        assert!(line_normal(&blob).is_none());
        assert!(line_normal(&line[..2]).is_none());
    }
}
