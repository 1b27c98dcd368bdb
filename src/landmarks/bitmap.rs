//! The apriltag library's own tag bitmaps (`apriltag_to_image`), behind a safe interface.

use super::LandmarkError;
use apriltag_sys as sys;
use serde::{Deserialize, Serialize};
use std::fmt;

/// The tag families the toolkit knows by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum TagFamily {
    #[default]
    Tag36h11,
    Tag25h9,
    Tag16h5,
}

impl TagFamily {
    pub fn name(&self) -> &'static str {
        match self {
            TagFamily::Tag36h11 => "tag36h11",
            TagFamily::Tag25h9 => "tag25h9",
            TagFamily::Tag16h5 => "tag16h5",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        [TagFamily::Tag36h11, TagFamily::Tag25h9, TagFamily::Tag16h5]
            .into_iter()
            .find(|f| f.name() == name)
    }
}

impl fmt::Display for TagFamily {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A tag's pixels, one byte per cell (0 black, 255 white), row-major, `size` x `size` cells.
/// The outermost ring is the white quiet zone the library draws; the black border spans
/// `width_at_border` cells, and that black square is what a tag's printed size measures.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TagBitmap {
    pub family: TagFamily,
    pub id: u32,
    pub size: usize,
    pub width_at_border: usize,
    pub cells: Vec<u8>,
}

impl TagBitmap {
    /// The cell at column `x`, row `y` (0 = black, 255 = white).
    pub fn cell(&self, x: usize, y: usize) -> u8 {
        self.cells[y * self.size + x]
    }
}

/// Owns a family created by the C library and destroys it on drop.
struct FamilyHandle {
    family: TagFamily,
    raw: *mut sys::apriltag_family_t,
}

impl FamilyHandle {
    fn create(family: TagFamily) -> Result<Self, LandmarkError> {
        // SAFETY: the create functions allocate and return a fully initialised family or null.
        let raw = unsafe {
            match family {
                TagFamily::Tag36h11 => sys::tag36h11_create(),
                TagFamily::Tag25h9 => sys::tag25h9_create(),
                TagFamily::Tag16h5 => sys::tag16h5_create(),
            }
        };
        if raw.is_null() {
            return Err(LandmarkError::FamilyUnavailable(family));
        }
        Ok(FamilyHandle { family, raw })
    }
}

impl Drop for FamilyHandle {
    fn drop(&mut self) {
        // SAFETY: `raw` came from the matching create function and is destroyed once.
        unsafe {
            match self.family {
                TagFamily::Tag36h11 => sys::tag36h11_destroy(self.raw),
                TagFamily::Tag25h9 => sys::tag25h9_destroy(self.raw),
                TagFamily::Tag16h5 => sys::tag16h5_destroy(self.raw),
            }
        }
    }
}

/// The bitmap of tag `id` of `family`, exactly as the apriltag library draws it.
pub fn tag_bitmap(family: TagFamily, id: u32) -> Result<TagBitmap, LandmarkError> {
    let handle = FamilyHandle::create(family)?;
    // SAFETY: `handle.raw` is a valid family for the lifetime of `handle`.
    let (count, width_at_border) = unsafe { ((*handle.raw).ncodes, (*handle.raw).width_at_border) };
    if id >= count {
        return Err(LandmarkError::NoSuchId { family, id, count });
    }
    // SAFETY: the id was checked against ncodes (the C code asserts it); the returned image is
    // owned by us and freed below after its rows are copied out.
    let cells = unsafe {
        let im = sys::apriltag_to_image(handle.raw, id as i32);
        if im.is_null() {
            return Err(LandmarkError::FamilyUnavailable(family));
        }
        let (w, h, stride) = (
            (*im).width as usize,
            (*im).height as usize,
            (*im).stride as usize,
        );
        let mut cells = Vec::with_capacity(w * h);
        for y in 0..h {
            let row = std::slice::from_raw_parts((*im).buf.add(y * stride), w);
            cells.extend_from_slice(row);
        }
        sys::image_u8_destroy(im);
        debug_assert_eq!(w, h);
        cells
    };
    let size = (cells.len() as f64).sqrt() as usize;
    Ok(TagBitmap {
        family,
        id,
        size,
        width_at_border: width_at_border as usize,
        cells,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tag36h11_bitmaps_have_the_documented_layout() {
        let b = tag_bitmap(TagFamily::Tag36h11, 0).unwrap();
        assert_eq!((b.size, b.width_at_border), (10, 8));
        // White quiet zone outside, black border inside it.
        for i in 0..10 {
            assert_eq!(b.cell(i, 0), 255);
            assert_eq!(b.cell(0, i), 255);
        }
        for i in 1..9 {
            assert_eq!(b.cell(i, 1), 0);
            assert_eq!(b.cell(1, i), 0);
        }
        assert_ne!(tag_bitmap(TagFamily::Tag36h11, 1).unwrap().cells, b.cells);
    }

    #[test]
    fn ids_beyond_the_family_are_refused() {
        let e = tag_bitmap(TagFamily::Tag36h11, 587).unwrap_err();
        assert_eq!(
            e,
            LandmarkError::NoSuchId {
                family: TagFamily::Tag36h11,
                id: 587,
                count: 587
            }
        );
        assert!(tag_bitmap(TagFamily::Tag16h5, 29).is_ok());
        assert!(tag_bitmap(TagFamily::Tag16h5, 30).is_err());
    }

    /// The vendored C library links and its detector finds its own bitmaps, scaled up.
    #[test]
    fn the_detector_finds_the_library_bitmaps() {
        let cell = 12;
        let ids = [0u32, 7, 42];
        let (w, h) = (ids.len() * 12 * cell + cell, 14 * cell);
        let mut img = apriltag::Image::zeros_with_alignment(w, h, 96).unwrap();
        let stride = img.stride();
        img.as_slice_mut().fill(255);
        for (k, &id) in ids.iter().enumerate() {
            let b = tag_bitmap(TagFamily::Tag36h11, id).unwrap();
            let (x0, y0) = (cell + k * 12 * cell, 2 * cell);
            for y in 0..b.size * cell {
                for x in 0..b.size * cell {
                    img.as_slice_mut()[(y0 + y) * stride + x0 + x] = b.cell(x / cell, y / cell);
                }
            }
        }
        let mut det = apriltag::Detector::builder()
            .add_family_bits(apriltag::Family::tag_36h11(), 1)
            .build()
            .unwrap();
        let mut found: Vec<u32> = det.detect(&img).iter().map(|d| d.id() as u32).collect();
        found.sort();
        assert_eq!(found, ids);
    }
}
