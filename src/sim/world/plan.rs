//! A plan view of a world as a PNG: solids by kind, tags in red, the route in blue.

use super::geom::{Rect2, SolidKind};
use super::occupancy::{write_png_bytes, OccupancyError};
use super::World;
use nalgebra::Vector2;
use std::path::Path;

struct Canvas {
    w: usize,
    h: usize,
    x0: f64,
    y1: f64,
    s: f64,
    px: Vec<u8>,
}

impl Canvas {
    fn to_px(&self, p: Vector2<f64>) -> (f64, f64) {
        ((p.x - self.x0) * self.s, (self.y1 - p.y) * self.s)
    }
    fn to_world(&self, px: f64, py: f64) -> Vector2<f64> {
        Vector2::new(self.x0 + px / self.s, self.y1 - py / self.s)
    }
    fn put(&mut self, x: isize, y: isize, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.w && (y as usize) < self.h {
            let i = 3 * (y as usize * self.w + x as usize);
            self.px[i..i + 3].copy_from_slice(&c);
        }
    }
    fn fill_rect(&mut self, r: &Rect2, c: [u8; 3]) {
        let (x0, y0, x1, y1) = r.aabb();
        let (a, b) = self.to_px(Vector2::new(x0, y1));
        let (e, f) = self.to_px(Vector2::new(x1, y0));
        for py in (b.floor() as isize).max(0)..=(f.ceil() as isize).min(self.h as isize - 1) {
            for px in (a.floor() as isize).max(0)..=(e.ceil() as isize).min(self.w as isize - 1) {
                let p = self.to_world(px as f64 + 0.5, py as f64 + 0.5);
                if r.contains(p, 0.0) {
                    self.put(px, py, c);
                }
            }
        }
    }
    fn dot(&mut self, p: Vector2<f64>, radius: f64, c: [u8; 3]) {
        let (cx, cy) = self.to_px(p);
        let r = radius.ceil() as isize;
        for dy in -r..=r {
            for dx in -r..=r {
                if ((dx * dx + dy * dy) as f64) <= radius * radius {
                    self.put(cx as isize + dx, cy as isize + dy, c);
                }
            }
        }
    }
    fn line(&mut self, a: Vector2<f64>, b: Vector2<f64>, width: f64, c: [u8; 3]) {
        let len_px = (b - a).norm() * self.s;
        let n = (len_px * 2.0).ceil().max(1.0) as usize;
        for k in 0..=n {
            self.dot(a + (b - a) * (k as f64 / n as f64), 0.5 * width, c);
        }
    }
}

fn colour(kind: SolidKind) -> [u8; 3] {
    match kind {
        SolidKind::Wall => [70, 70, 70],
        SolidKind::DoorFrame => [150, 150, 150],
        SolidKind::Box => [150, 110, 60],
        SolidKind::TableTop => [214, 180, 130],
        SolidKind::TableLeg => [120, 85, 40],
        SolidKind::ChairSeat => [90, 130, 210],
        SolidKind::ChairLeg => [40, 50, 120],
        SolidKind::ChairBack => [40, 70, 160],
    }
}

impl World {
    /// Writes a plan view (north up) at `px_per_m` pixels per metre: floor white with a 1 m grid,
    /// solids coloured by kind (the higher drawn over the lower, so a table top hides its
    /// legs; walls dark grey, tables tan, chairs blue), tags as red bars on their faces, the route
    /// as sampled for a perfect user in blue, the start as a green dot with a heading tick.
    pub fn write_plan_png(&self, path: &Path, px_per_m: f64) -> Result<(), OccupancyError> {
        let s = if px_per_m.is_finite() {
            px_per_m.clamp(5.0, 400.0)
        } else {
            50.0
        };
        let b = self.bounds();
        let margin = 0.5;
        let (x0, x1) = (b.min.x - margin, b.max.x + margin);
        let (y0, y1) = (b.min.y - margin, b.max.y + margin);
        let w = ((x1 - x0) * s).ceil() as usize;
        let h = ((y1 - y0) * s).ceil() as usize;
        if w * h > 50_000_000 {
            return Err(OccupancyError::Invalid(format!(
                "a {w} x {h} plan is too large; use fewer pixels per metre"
            )));
        }
        let mut c = Canvas {
            w,
            h,
            x0,
            y1,
            s,
            px: vec![255; 3 * w * h],
        };
        // 1 m grid.
        for gx in (x0.ceil() as i64)..=(x1.floor() as i64) {
            c.line(
                Vector2::new(gx as f64, y0),
                Vector2::new(gx as f64, y1),
                1.0,
                [225, 225, 225],
            );
        }
        for gy in (y0.ceil() as i64)..=(y1.floor() as i64) {
            c.line(
                Vector2::new(x0, gy as f64),
                Vector2::new(x1, gy as f64),
                1.0,
                [225, 225, 225],
            );
        }
        let mut order: Vec<usize> = (0..self.solids().len()).collect();
        order.sort_by(|&a, &b| self.solids()[a].z_max.total_cmp(&self.solids()[b].z_max));
        for i in order {
            let sd = &self.solids()[i];
            c.fill_rect(&sd.footprint, colour(sd.kind));
        }
        for (t, (si, face)) in self.tags().iter().zip(self.tag_faces()) {
            let (n, _, along, _) = self.solids()[*si].face_frame(*face);
            let ct = t.world_from_tag.translation.vector;
            let centre = Vector2::new(ct.x, ct.y) + n * 0.03;
            let half = along * (0.5 * t.size_m);
            c.line(centre - half, centre + half, 5.0, [220, 20, 20]);
        }
        let poses = self.route().sample_poses(0.02, 0.5);
        for p in poses.windows(2) {
            c.line(p[0].translation(), p[1].translation(), 2.0, [0, 110, 255]);
        }
        let st = self.route().start;
        c.dot(st.translation(), 6.0, [0, 170, 0]);
        let tip = st.translation() + Vector2::new(st.heading.cos(), st.heading.sin()) * 0.4;
        c.line(st.translation(), tip, 3.0, [0, 170, 0]);
        write_png_bytes(path, w as u32, h as u32, png::ColorType::Rgb, &c.px)
    }
}
