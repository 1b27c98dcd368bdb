//! Whether the apriltag library's JPEG decoder (`pjpeg.c`) can be handed a file safely.
//!
//! `pjpeg` trusts its input: an AC run past the 64th coefficient writes outside a block on its
//! stack, a table index from the file reads outside its arrays, a scan without components or a
//! component sampled 0 times divides by zero, a frame redefined after its scan leaves a null
//! image that is then copied, and a large frame overflows its size arithmetic. The fuzzer found
//! the first with a mutated photo that the Rust decoder accepts. [`pjpeg_can_decode`] walks the
//! file exactly as `pjpeg` does (its bit reader, markers, tables and entropy decoding, without the
//! IDCT) and says no at the first step that would misbehave; such files are decoded in Rust only.

/// Frames larger than this (padded to whole blocks) are not handed over: `pjpeg` computes their
/// size in `int` and would take seconds on a corrupt one.
const MAX_PIXELS: u64 = 40_000_000;

/// `pjpeg`'s bit reader: bytes past the end read as 0xff ("hallucinated"), 0xff 0x00 is one
/// 0xff.
struct Bits<'a> {
    data: &'a [u8],
    pos: usize,
    bits: u64,
    avail: u32,
    /// Bytes made up past the end: a runaway read stops the walk.
    made_up: usize,
}

impl Bits<'_> {
    fn ensure(&mut self, n: u32) {
        while self.avail < n {
            let byte = if self.pos >= self.data.len() {
                self.made_up += 1;
                0xff
            } else {
                let b = self.data[self.pos];
                self.pos += 1;
                if b == 0xff && self.pos < self.data.len() && self.data[self.pos] == 0 {
                    self.pos += 1;
                }
                b
            };
            self.bits = (self.bits << 8) | byte as u64;
            self.avail += 8;
        }
    }

    fn peek(&mut self, n: u32) -> u32 {
        self.ensure(n);
        ((self.bits >> (self.avail - n)) & ((1u64 << n) - 1)) as u32
    }

    fn take(&mut self, n: u32) -> u32 {
        let v = self.peek(n);
        self.avail -= n;
        v
    }

    fn skip_bytes(&mut self, n: i64) {
        // pjpeg adds a possibly negative count to an unsigned position.
        self.pos = (self.pos as i64).saturating_add(n).max(0) as usize;
    }

    fn align_to_byte(&mut self) {
        self.avail -= self.avail & 7;
    }

    fn more(&self) -> bool {
        self.avail > 0 || self.pos < self.data.len()
    }
}

#[derive(Clone, Copy, Default)]
struct Component {
    id: u32,
    scale_x: u32,
    scale_y: u32,
    quant: u32,
    tables: u32,
    /// Filled by a scan after the frame was (last) defined.
    decoded: bool,
}

/// Whether `pjpeg_create_from_buffer` and `pjpeg_to_u8_baseline` would decode `jpeg` without
/// misbehaving (their result may still be an error code, which the caller handles).
pub fn pjpeg_can_decode(jpeg: &[u8]) -> bool {
    walk(jpeg).is_some()
}

/// `Some(())` when the decode would end well (or with an error code), `None` at the first unsafe
/// step.
fn walk(jpeg: &[u8]) -> Option<()> {
    let mut b = Bits {
        data: jpeg,
        pos: 0,
        bits: 0,
        avail: 0,
        made_up: 0,
    };
    // Code length for each 16-bit prefix, and the symbol, per table (DC 0, 1; AC 2, 3).
    let mut tables: Vec<Vec<(u8, u8)>> = vec![Vec::new(); 4];
    let mut components: Vec<Component> = Vec::new();
    let (mut width, mut height) = (0u32, 0u32);
    let mut reset_interval = 0u32;
    let mut reset_next = 0u32;
    let ok_end = |components: &[Component]| components.first().map(|c| c.decoded);
    while b.more() {
        if b.made_up > 1 << 20 {
            return None;
        }
        b.align_to_byte();
        while b.take(8) != 0xff {
            if b.made_up > 1 << 20 {
                return None;
            }
        }
        let marker = b.take(8);
        match marker {
            0xd8 => {}
            0xe0 | 0xe1 | 0xe2 | 0xe6 | 0xfe => {
                let len = b.take(16) as i64;
                if b.avail != 0 {
                    return None;
                }
                b.skip_bytes(len - 2);
            }
            0xdb => {
                let len = b.take(16) as i64;
                if (len - 2) % 65 != 0 {
                    return PJPEG_ERROR_CODE;
                }
                let mut off = 0;
                while off < len - 2 {
                    let pq = b.take(8);
                    if pq & 0xf0 != 0 || pq & 0x0f >= 4 {
                        return PJPEG_ERROR_CODE;
                    }
                    for _ in 0..64 {
                        b.take(8);
                    }
                    off += 65;
                }
            }
            0xc0 => {
                b.take(16);
                if b.take(8) != 8 {
                    return PJPEG_ERROR_CODE;
                }
                height = b.take(16);
                width = b.take(16);
                let n = b.take(8);
                if !(1..=3).contains(&n) {
                    return PJPEG_ERROR_CODE;
                }
                components = (0..n)
                    .map(|_| {
                        let id = b.take(8);
                        let hv = b.take(8);
                        let quant = b.take(8);
                        Component {
                            id,
                            scale_x: hv >> 4,
                            scale_y: hv & 0x0f,
                            quant,
                            ..Component::default()
                        }
                    })
                    .collect();
            }
            0xc1..=0xc3 | 0xc5..=0xcb | 0xcd..=0xcf => return PJPEG_ERROR_CODE,
            0xc4 => {
                let mut len = (b.take(16) as u16).wrapping_sub(2);
                while len > 0 {
                    let tcth = b.take(8);
                    len = len.wrapping_sub(1);
                    let (tc, th) = (tcth >> 4, tcth & 0x0f);
                    if tc >= 2 || th >= 2 {
                        return PJPEG_ERROR_CODE;
                    }
                    let mut counts = [0u32; 17];
                    for c in counts.iter_mut().skip(1) {
                        *c = b.take(8);
                        len = len.wrapping_sub(*c as u16);
                    }
                    len = len.wrapping_sub(16);
                    let table = &mut tables[(tc * 2 + th) as usize];
                    table.clear();
                    table.resize(1 << 16, (0, 0));
                    let mut pos = 0u32;
                    for (nbits, &count) in counts.iter().enumerate().skip(1) {
                        let fill = 1u32 << (16 - nbits);
                        for _ in 0..count {
                            let symbol = b.take(8) as u8;
                            if pos + fill > 0xffff {
                                return PJPEG_ERROR_CODE;
                            }
                            for _ in 0..fill {
                                table[pos as usize] = (nbits as u8, symbol);
                                pos += 1;
                            }
                        }
                    }
                }
            }
            0xda => {
                b.take(16);
                let ns = b.take(8);
                let mut scan = Vec::new();
                for _ in 0..ns {
                    let id = b.take(8);
                    let j = components.iter().position(|c| c.id == id);
                    let Some(j) = j else {
                        return PJPEG_ERROR_CODE;
                    };
                    components[j].tables = b.take(8);
                    scan.push(j);
                }
                let (ss, se, a) = (b.take(8), b.take(8), b.take(8));
                if ss != 0 || se != 0x3f || a != 0 {
                    return PJPEG_ERROR_CODE;
                }
                // pjpeg divides by the MCU size: no components, or one sampled 0 times.
                let mcu_x = scan.iter().map(|&j| components[j].scale_x * 8).max()?;
                let mcu_y = scan.iter().map(|&j| components[j].scale_y * 8).max()?;
                if mcu_x == 0 || mcu_y == 0 {
                    return None;
                }
                // max_u8 in pjpeg: a factor above 31 would wrap.
                if scan
                    .iter()
                    .any(|&j| components[j].scale_x > 4 || components[j].scale_y > 4)
                {
                    return None;
                }
                let mcus_x = width.div_ceil(mcu_x) as u64;
                let mcus_y = height.div_ceil(mcu_y) as u64;
                for &j in &scan {
                    let c = components[j];
                    let w = mcus_x * c.scale_x as u64 * 8;
                    let h = mcus_y * c.scale_y as u64 * 8;
                    if (w + 32) * h > MAX_PIXELS {
                        return None;
                    }
                    // Table indices come from the file.
                    if c.quant >= 4 || c.tables >> 4 >= 4 || 2 + (c.tables & 0x0f) >= 4 {
                        return None;
                    }
                }
                let mut reset_count = 0;
                for _ in 0..mcus_y * mcus_x {
                    if reset_interval > 0 && reset_count == reset_interval {
                        b.align_to_byte();
                        loop {
                            let v = b.take(8);
                            if b.pos > b.data.len() || b.made_up > 0 {
                                return PJPEG_ERROR_CODE;
                            }
                            if v == 0xff {
                                break;
                            }
                        }
                        if b.take(8) != 0xd0 + reset_next {
                            return PJPEG_ERROR_CODE;
                        }
                        reset_count = 0;
                        reset_next = (reset_next + 1) & 7;
                    }
                    for &j in &scan {
                        let c = components[j];
                        let (dc, ac) = ((c.tables >> 4) as usize, (2 + (c.tables & 0x0f)) as usize);
                        for _ in 0..c.scale_x * c.scale_y {
                            if tables[dc].is_empty() || tables[ac].is_empty() {
                                return PJPEG_ERROR_CODE;
                            }
                            let (n, symbol) = tables[dc][b.peek(16) as usize];
                            b.take(n as u32);
                            b.take((symbol & 0x0f) as u32);
                            let mut k = 1u32;
                            while k < 64 {
                                let (n, symbol) = tables[ac][b.peek(16) as usize];
                                b.take(n as u32);
                                if symbol == 0 {
                                    break;
                                }
                                b.take((symbol & 0x0f) as u32);
                                k += (symbol >> 4) as u32;
                                if k > 63 {
                                    return None;
                                }
                                k += 1;
                            }
                            if b.made_up > 1 << 20 {
                                return None;
                            }
                        }
                    }
                    reset_count += 1;
                }
                for &j in &scan {
                    components[j].decoded = true;
                }
            }
            0xd9 => return ok_end(&components).filter(|&d| d).map(|_| ()),
            0xdd => {
                if b.take(16) != 4 {
                    return PJPEG_ERROR_CODE;
                }
                reset_interval = b.take(16);
            }
            _ => {
                let len = b.take(16) as i64;
                if b.avail != 0 {
                    return None;
                }
                b.skip_bytes(len - 2);
            }
        }
    }
    // The input ran out without an end-of-image: pjpeg returns success all the same.
    ok_end(&components).filter(|&d| d).map(|_| ())
}

/// Where pjpeg returns an error code, which is safe (it frees what it made).
const PJPEG_ERROR_CODE: Option<()> = Some(());

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_and_empty_input_are_refused_or_end_in_an_error_code() {
        assert!(!pjpeg_can_decode(&[]), "no frame decoded: a null image");
        assert!(!pjpeg_can_decode(&[0xff, 0xd8, 0xff, 0xd9]));
        // A frame without a scan leaves component 0 without data.
        let frame = [
            0xff, 0xd8, 0xff, 0xc0, 0, 11, 8, 0, 8, 0, 8, 1, 1, 0x11, 0, 0xff, 0xd9,
        ];
        assert!(!pjpeg_can_decode(&frame));
        // A scan naming no component would divide by zero.
        let mut empty_scan = frame[..15].to_vec();
        empty_scan.extend([0xff, 0xda, 0, 6, 0, 0, 0x3f, 0, 0xff, 0xd9]);
        assert!(!pjpeg_can_decode(&empty_scan));
    }
}
