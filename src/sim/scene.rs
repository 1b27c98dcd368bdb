//! What a sensor renderer needs of a world: rays in, the first surface out.
//!
//! The world model implements [`Scene`]; the Kinect renderer only sees this trait, so either side
//! can change without the other (and the renderer is testable against a tiny hand-made scene).

use crate::landmarks::TagFamily;
use nalgebra::{Point3, Vector3};

/// Where a ray first meets a surface of the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneHit {
    /// Distance along the (unit) ray direction, metres.
    pub distance: f64,
    /// Unit surface normal at the hit, facing the ray's origin (world frame).
    pub normal: Vector3<f64>,
    /// Diffuse reflectance of the surface in [0, 1] (grey world).
    pub albedo: f32,
    /// Set when the hit lies on an AprilTag (its black square or its white quiet zone).
    pub tag: Option<TagHit>,
}

/// A hit on a tag, in the tag's own face coordinates as seen from the front: `u` to the right,
/// `v` down, both in units of the black square's side, `(0, 0)` at its top-left corner and
/// `(1, 1)` at its bottom-right. The white quiet zone around it has `u` or `v` in
/// `[-q, 0) U (1, 1 + q]` with `q = 1 / width_at_border` (one bitmap cell).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TagHit {
    pub family: TagFamily,
    pub id: u32,
    pub u: f64,
    pub v: f64,
}

/// Anything rays can be cast into. All coordinates in the world frame (z up, floor at z = 0).
pub trait Scene: Sync {
    /// The first surface along `origin + s * direction` for `0 < s <= max_distance`, `direction`
    /// being a unit vector. `None` when nothing is hit within range.
    fn raycast(
        &self,
        origin: &Point3<f64>,
        direction: &Vector3<f64>,
        max_distance: f64,
    ) -> Option<SceneHit>;

    /// [`Scene::raycast`] for many rays from one origin: `out[i]` is the first surface along
    /// `directions[i]` within `max_distance` (`directions` and `out` have the same length).
    ///
    /// Renderers cast a whole image column per call. Scenes that can share work between the
    /// rays of a batch override this (the [`World`](super::world::World) does when the rays all
    /// lie in one vertical half-plane through the origin, which is what a level camera's image
    /// columns are); the results must be those of `raycast` ray by ray, up to rounding and to
    /// ties between coincident surfaces. The default simply casts each ray on its own.
    fn raycast_batch(
        &self,
        origin: &Point3<f64>,
        directions: &[Vector3<f64>],
        max_distance: f64,
        out: &mut [Option<SceneHit>],
    ) {
        assert_eq!(directions.len(), out.len(), "one output per direction");
        for (d, o) in directions.iter().zip(out.iter_mut()) {
            *o = self.raycast(origin, d, max_distance);
        }
    }

    /// [`Scene::raycast_batch`] for a depth image, which needs the hits' distances and normals
    /// only: a scene may leave [`SceneHit::tag`] `None` (the world then skips looking up the tag
    /// under every hit). The default is `raycast_batch`.
    fn raycast_batch_geometry(
        &self,
        origin: &Point3<f64>,
        directions: &[Vector3<f64>],
        max_distance: f64,
        out: &mut [Option<SceneHit>],
    ) {
        self.raycast_batch(origin, directions, max_distance, out);
    }
}
