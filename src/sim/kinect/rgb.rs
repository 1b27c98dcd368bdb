//! The RGB stream: shading, tag area sampling, blur, noise, exposure and gamma.

use super::{KinectRenderer, RayGen, LUT_STEPS};
use crate::geometry::Pose3;
use crate::landmarks::{TagBitmap, TagFamily};
use crate::sensors::RgbImage;
use crate::sim::scene::{Scene, SceneHit};
use nalgebra::Vector3;
use rand::Rng;
use std::sync::Arc;

type CachedBitmap = ((TagFamily, u32), Option<Arc<TagBitmap>>);

/// The renderer's bitmap cache with the last tag looked up kept at hand (tags come in runs).
struct Shader<'a> {
    renderer: &'a KinectRenderer,
    light: Vector3<f64>,
    last: Option<CachedBitmap>,
}

impl Shader<'_> {
    /// Linear radiance leaving `hit` toward the camera (the background where nothing is hit).
    #[inline]
    fn shade(&mut self, hit: Option<SceneHit>) -> f32 {
        let o = &self.renderer.options.rgb;
        let Some(hit) = hit else {
            return o.background;
        };
        let albedo = match hit.tag {
            Some(tag) => {
                let key = (tag.family, tag.id);
                if self.last.as_ref().is_none_or(|(k, _)| *k != key) {
                    self.last = Some((key, self.renderer.bitmap(tag.family, tag.id)));
                }
                match self.last.as_ref().and_then(|(_, b)| b.as_deref()) {
                    Some(b) => {
                        let cell = cell_value(b, tag.u, tag.v) as f32 / 255.0;
                        o.tag_black_albedo + (hit.albedo - o.tag_black_albedo) * cell
                    }
                    None => hit.albedo,
                }
            }
            None => hit.albedo,
        };
        let lambert = hit.normal.dot(&self.light).max(0.0) as f32;
        let l = albedo * (o.ambient + o.diffuse * lambert);
        if o.fog_per_m > 0.0 {
            let t = (-o.fog_per_m * hit.distance as f32).exp();
            l * t + o.background * (1.0 - t)
        } else {
            l
        }
    }
}

/// The bitmap cell under tag coordinates `(u, v)` (units of the black square, quiet zone one cell
/// beyond): nearest-cell lookup, white outside the bitmap.
#[inline]
fn cell_value(b: &TagBitmap, u: f64, v: f64) -> u8 {
    let wab = b.width_at_border as f64;
    let offset = (b.size as f64 - wab) / 2.0;
    let (x, y) = ((u * wab + offset).floor(), (v * wab + offset).floor());
    let size = b.size as f64;
    if !(x >= 0.0 && y >= 0.0 && x < size && y < size) {
        return 255;
    }
    b.cells
        .get(y as usize * b.size + x as usize)
        .copied()
        .unwrap_or(255)
}

pub(super) fn render<S: Scene, R: Rng + ?Sized>(
    renderer: &KinectRenderer,
    scene: &S,
    world_from_rgb_camera: &Pose3,
    rng: &mut R,
) -> RgbImage {
    let k = renderer.rgb;
    let o = renderer.options.rgb;
    let (w, h) = (k.width_px as usize, k.height_px as usize);
    let rays = RayGen::new(world_from_rgb_camera, &k);
    let mut shader = Shader {
        renderer,
        light: o.light_towards_world.normalize(),
        last: None,
    };
    let mut lin = vec![0f32; w * h];
    let mut tagged = vec![false; w * h];
    // Pass 1: one ray per pixel centre, a column at a time (see `RayGen::column`).
    let (mut dirs, mut norms) = (Vec::with_capacity(h), Vec::with_capacity(h));
    let mut hits = vec![None; h];
    for u in 0..w {
        rays.pixel_column(u, &mut dirs, &mut norms);
        scene.raycast_batch(&rays.origin, &dirs, o.max_distance_m, &mut hits);
        for (v, &hit) in hits.iter().enumerate() {
            tagged[v * w + u] = hit.is_some_and(|h| h.tag.is_some());
            lin[v * w + u] = shader.shade(hit);
        }
    }
    // Pass 2: area-sample the footprints of pixels on or next to a tag, where the 3x3 centre
    // samples differ (a footprint crossing an edge always has a neighbour centre across it, for
    // bitmap cells of at least a pixel); uniform cell interiors keep their exact centre value.
    let n = o.supersampling as usize;
    if n > 1 {
        let mut refine = vec![false; w * h];
        let row_tagged: Vec<bool> = tagged
            .chunks_exact(w)
            .map(|r| r.iter().any(|&t| t))
            .collect();
        for v in 0..h {
            let (v0, v1) = (v.saturating_sub(1), (v + 1).min(h - 1));
            if !row_tagged[v0..=v1].iter().any(|&t| t) {
                continue;
            }
            for u in 0..w {
                let (u0, u1) = (u.saturating_sub(1), (u + 1).min(w - 1));
                let mut near_tag = false;
                let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
                for vv in v0..=v1 {
                    let row = vv * w;
                    near_tag |= tagged[row + u0..=row + u1].iter().any(|&t| t);
                    for &l in &lin[row + u0..=row + u1] {
                        lo = lo.min(l);
                        hi = hi.max(l);
                    }
                }
                refine[v * w + u] = near_tag && hi - lo > 1e-4;
            }
        }
        // Sub-rays of one sub-sample column (one `px`) of one image column share a vertical
        // plane: cast them as one batch. Shades are summed per pixel in row-major sub-sample
        // order, as a pixel-by-pixel loop would.
        let inv = 1.0 / (n * n) as f32;
        let mut rows = Vec::new();
        let mut shades = Vec::new();
        for u in 0..w {
            rows.clear();
            rows.extend((0..h).filter(|&v| refine[v * w + u]));
            if rows.is_empty() {
                continue;
            }
            shades.clear();
            shades.resize(rows.len() * n * n, 0.0f32);
            for i in 0..n {
                let px = u as f64 + (i as f64 + 0.5) / n as f64 - 0.5;
                let pys = rows.iter().flat_map(|&v| {
                    (0..n).map(move |j| v as f64 + (j as f64 + 0.5) / n as f64 - 0.5)
                });
                rays.column(px, pys, &mut dirs, &mut norms);
                hits.clear();
                hits.resize(dirs.len(), None);
                scene.raycast_batch(&rays.origin, &dirs, o.max_distance_m, &mut hits);
                for (k, &hit) in hits.iter().enumerate() {
                    let (r, j) = (k / n, k % n);
                    shades[(r * n + j) * n + i] = shader.shade(hit);
                }
            }
            for (r, &v) in rows.iter().enumerate() {
                let sum: f32 = shades[r * n * n..(r + 1) * n * n].iter().sum();
                lin[v * w + u] = sum * inv;
            }
        }
    }
    drop(tagged);
    // Optics: separable Gaussian blur.
    if !renderer.blur_kernel.is_empty() {
        blur(&mut lin, w, h, &renderer.blur_kernel);
    }
    // Sensor: exposure, noise per channel, gamma.
    let mut img = RgbImage::new(w, h);
    let lut = &renderer.gamma_lut;
    let scale = (LUT_STEPS - 1) as f32;
    let mut gauss = renderer.gauss();
    // Scale factors folded into LUT units once; the index is clamped in f32 and then
    // truncated (exact: it is a non-negative integer-valued float below the LUT size).
    let gains = o.tint.map(|t| o.gain * t * scale);
    let noise = o.noise_sigma * scale;
    let lut: &[u8; LUT_STEPS] = lut.as_slice().try_into().expect("gamma LUT size");
    for (px, &l) in img.data.chunks_exact_mut(3).zip(lin.iter()) {
        for (out, g) in px.iter_mut().zip(gains) {
            let mut val = g * l + 0.5;
            if noise > 0.0 {
                val += noise * gauss.sample(rng);
            }
            let idx = val.clamp(0.0, scale) as usize;
            *out = lut[idx.min(LUT_STEPS - 1)];
        }
    }
    img
}

/// Separable Gaussian blur with clamped edges; `half` is the kernel from its centre outwards.
fn blur(img: &mut [f32], w: usize, h: usize, half: &[f32]) {
    let mut tmp = vec![0f32; w * h];
    // Horizontal into tmp.
    for y in 0..h {
        let row = &img[y * w..(y + 1) * w];
        let out = &mut tmp[y * w..(y + 1) * w];
        for x in 0..w {
            let mut s = half[0] * row[x];
            for (i, &kv) in half.iter().enumerate().skip(1) {
                let a = row[x.saturating_sub(i)];
                let b = row[(x + i).min(w - 1)];
                s += kv * (a + b);
            }
            out[x] = s;
        }
    }
    // Vertical back into img, a row at a time (cache friendly).
    for y in 0..h {
        let out = &mut img[y * w..(y + 1) * w];
        let centre = &tmp[y * w..(y + 1) * w];
        for (o, &c) in out.iter_mut().zip(centre) {
            *o = half[0] * c;
        }
        for (i, &kv) in half.iter().enumerate().skip(1) {
            let up = &tmp[y.saturating_sub(i) * w..][..w];
            let down = &tmp[(y + i).min(h - 1) * w..][..w];
            for ((o, &a), &b) in out.iter_mut().zip(up).zip(down) {
                *o += kv * (a + b);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blur_keeps_a_constant_image_and_spreads_a_point() {
        let (w, h) = (9, 7);
        let k = [0.4f32, 0.2, 0.1];
        let mut img = vec![0.5f32; w * h];
        blur(&mut img, w, h, &k);
        assert!(img.iter().all(|v| (v - 0.5).abs() < 1e-6));
        let mut img = vec![0.0f32; w * h];
        img[3 * w + 4] = 1.0;
        blur(&mut img, w, h, &k);
        assert!((img.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert!((img[3 * w + 4] - 0.16).abs() < 1e-6);
        assert!((img[3 * w + 5] - 0.08).abs() < 1e-6);
    }

    #[test]
    fn cells_follow_the_documented_tag_coordinates() {
        let b = crate::landmarks::tag_bitmap(TagFamily::Tag36h11, 0).unwrap();
        // The black border starts at u = 0 and the quiet zone is the cell before it.
        assert_eq!(cell_value(&b, 0.01, 0.5), 0);
        assert_eq!(cell_value(&b, -0.01, 0.5), 255);
        assert_eq!(cell_value(&b, 0.99, 0.99), 0);
        assert_eq!(cell_value(&b, 1.01, 0.5), 255);
        assert_eq!(cell_value(&b, 5.0, f64::NAN), 255);
        // Interior cell (2, 2) of the bitmap is at u, v in [1/8, 2/8).
        assert_eq!(cell_value(&b, 0.19, 0.19), b.cell(2, 2));
    }
}
