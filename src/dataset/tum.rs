//! TUM trajectory files: one pose per line, `timestamp tx ty tz qx qy qz qw`, `#` starts a comment.

use super::error::DatasetError;
use crate::geometry::{pose3_from_tum, Pose3};
use std::io::Write;
use std::path::Path;

/// Timestamped 3-D poses, in strictly increasing time order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    pub stamps: Vec<f64>,
    pub poses: Vec<Pose3>,
}

impl Trajectory {
    pub fn len(&self) -> usize {
        self.stamps.len()
    }
    pub fn is_empty(&self) -> bool {
        self.stamps.is_empty()
    }
    pub fn push(&mut self, t: f64, pose: Pose3) {
        self.stamps.push(t);
        self.poses.push(pose);
    }
    /// Length of the path through the positions, in metres.
    pub fn path_length(&self) -> f64 {
        self.poses
            .windows(2)
            .map(|w| (w[1].translation.vector - w[0].translation.vector).norm())
            .sum()
    }
}

/// Parses TUM trajectory text. `file` only names the source in errors. Timestamps must increase
/// (a recorded dataset's ground truth); [`parse_tum_as_recorded`] takes them as they come.
pub fn parse_tum_trajectory(file: &Path, text: &str) -> Result<Trajectory, DatasetError> {
    parse_tum(file, text, true).map(|(t, _)| t)
}

/// Where a trajectory's timestamps do not increase: read in file order all the same.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StampOrder {
    /// Lines whose timestamp equals the previous line's.
    pub repeated: usize,
    /// Lines whose timestamp is before the previous line's.
    pub backwards: usize,
    /// The first such line (1-based), if any.
    pub first_line: Option<usize>,
}

/// Parses TUM trajectory text as evo reads it: every pose in file order, timestamps repeated or
/// going back included (they are counted). Files from other people's tools do both.
pub fn parse_tum_as_recorded(
    file: &Path,
    text: &str,
) -> Result<(Trajectory, StampOrder), DatasetError> {
    parse_tum(file, text, false)
}

/// Reads a TUM trajectory file as evo does ([`parse_tum_as_recorded`]).
pub fn read_tum_as_recorded(file: &Path) -> Result<(Trajectory, StampOrder), DatasetError> {
    let text = std::fs::read_to_string(file)
        .map_err(|e| DatasetError::file(file, format!("cannot read: {e}")))?;
    parse_tum_as_recorded(file, &text)
}

/// The largest position coordinate read (1,000 km): beyond it a value is a corrupted field, and
/// its square would overflow the error statistics.
pub const MAX_ABS_POSITION_M: f64 = 1e6;

fn parse_tum(
    file: &Path,
    text: &str,
    strict: bool,
) -> Result<(Trajectory, StampOrder), DatasetError> {
    let mut traj = Trajectory::default();
    // About 60 bytes a line in TUM's own files and in evo's output.
    traj.stamps.reserve(text.len() / 60);
    traj.poses.reserve(text.len() / 60);
    let mut order = StampOrder::default();
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let v = match plain_line(line.as_bytes()) {
            Some(v) => v,
            None => general_line(file, line_no, line)?,
        };
        if !v[0].is_finite() {
            return Err(DatasetError::line(
                file,
                line_no,
                format!("timestamp `{}` is not finite", field_text(line, 0)),
            ));
        }
        if let Some(k) = (1..4).find(|&k| v[k].abs() > MAX_ABS_POSITION_M) {
            return Err(DatasetError::line(
                file,
                line_no,
                format!(
                    "field {} `{}` is beyond {MAX_ABS_POSITION_M:e} m: not a position",
                    k + 1,
                    field_text(line, k)
                ),
            ));
        }
        let pose =
            pose3_from_tum([v[1], v[2], v[3]], [v[4], v[5], v[6], v[7]]).ok_or_else(|| {
                DatasetError::line(
                    file,
                    line_no,
                    "pose has a non-finite value or a zero quaternion",
                )
            })?;
        if let Some(&last) = traj.stamps.last() {
            if v[0] <= last && !strict {
                if v[0] == last {
                    order.repeated += 1;
                } else {
                    order.backwards += 1;
                }
                order.first_line.get_or_insert(line_no);
            } else if v[0] <= last {
                return Err(DatasetError::line(
                    file,
                    line_no,
                    format!(
                        "timestamp {} does not increase (previous {last})",
                        field_text(line, 0)
                    ),
                ));
            }
        }
        traj.push(v[0], pose);
    }
    Ok((traj, order))
}

/// The common line in one pass: eight plain decimals (see [`parse_decimal`]) between ASCII
/// whitespace and commas, parsed as they are scanned. `None` for anything else, which
/// [`general_line`] then reads or refuses with a reason. The digit loop repeats
/// `parse_decimal`'s with the separator test fused in: a shared helper measured 5-25 % slower
/// (2026-12-24), and the tests hold the two to the same bits.
fn plain_line(bytes: &[u8]) -> Option<[f64; 8]> {
    let is_separator = |b: u8| b.is_ascii_whitespace() || b == b',';
    let mut v = [0.0; 8];
    let (mut n, mut i) = (0, 0);
    loop {
        while i < bytes.len() && is_separator(bytes[i]) {
            i += 1;
        }
        if i == bytes.len() {
            break;
        }
        let slot = v.get_mut(n)?;
        let negative = bytes[i] == b'-';
        if negative || bytes[i] == b'+' {
            i += 1;
        }
        let mut mantissa: u64 = 0;
        let (mut count, mut fraction_digits, mut seen_point) = (0usize, 0usize, false);
        while let Some(&b) = bytes.get(i) {
            match b {
                b'0'..=b'9' if count < 19 => {
                    mantissa = mantissa * 10 + u64::from(b - b'0');
                    count += 1;
                    fraction_digits += usize::from(seen_point);
                }
                b'.' if !seen_point => seen_point = true,
                _ if is_separator(b) => break,
                _ => return None,
            }
            i += 1;
        }
        if count == 0 || mantissa >= 1 << 53 || fraction_digits >= EXACT_POWERS_OF_TEN.len() {
            return None;
        }
        let value = mantissa as f64 / EXACT_POWERS_OF_TEN[fraction_digits];
        *slot = if negative { -value } else { value };
        n += 1;
    }
    (n == 8).then_some(v)
}

/// Any other line: eight fields, each a number as `str::parse` reads it, or the reason not.
fn general_line(file: &Path, line_no: usize, line: &str) -> Result<[f64; 8], DatasetError> {
    let mut fields = [""; 8];
    let found = split_fields(line, &mut fields);
    if found != 8 {
        return Err(DatasetError::line(
            file,
            line_no,
            format!("expected 8 fields `timestamp tx ty tz qx qy qz qw`, found {found}"),
        ));
    }
    let mut v = [0.0; 8];
    for (k, f) in fields.iter().enumerate() {
        v[k] = parse_decimal(f).ok_or_else(|| {
            DatasetError::line(
                file,
                line_no,
                format!("field {} `{f}` is not a number", k + 1),
            )
        })?;
    }
    Ok(v)
}

/// Field `k` of a line as written (for error messages).
fn field_text(line: &str, k: usize) -> &str {
    let mut fields = [""; 8];
    split_fields(line, &mut fields);
    fields.get(k).copied().unwrap_or("")
}

/// Splits a line at whitespace (any Unicode whitespace, as this reader always has) and commas,
/// keeping the first `out.len()` fields; returns how many fields the line has. For the lines
/// [`plain_line`] does not take; nothing allocated.
fn split_fields<'a>(line: &'a str, out: &mut [&'a str]) -> usize {
    let fields = line
        .split(|c: char| c.is_whitespace() || c == ',')
        .filter(|f| !f.is_empty());
    let mut count = 0;
    for field in fields {
        if let Some(slot) = out.get_mut(count) {
            *slot = field;
        }
        count += 1;
    }
    count
}

/// Powers of ten that f64 holds exactly.
const EXACT_POWERS_OF_TEN: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// A decimal field as f64, rounded exactly as `str::parse` rounds it. The common form of
/// trajectory files, `[-+]digits[.digits]` with at most 15-16 significant digits, takes Clinger's
/// fast path: the digits as an integer below 2^53 divided by an exact power of ten is one
/// correctly rounded division. Everything else (exponents, long mantissas, `nan`) goes to
/// `str::parse`. Reading files is most of `rollator ate`'s time.
fn parse_decimal(field: &str) -> Option<f64> {
    let bytes = field.as_bytes();
    let (negative, digits) = match bytes.first() {
        Some(b'-') => (true, &bytes[1..]),
        Some(b'+') => (false, &bytes[1..]),
        _ => (false, bytes),
    };
    let mut mantissa: u64 = 0;
    let (mut count, mut fraction_digits, mut seen_point) = (0usize, 0usize, false);
    for &b in digits {
        match b {
            b'0'..=b'9' if count < 19 => {
                mantissa = mantissa * 10 + u64::from(b - b'0');
                count += 1;
                fraction_digits += usize::from(seen_point);
            }
            b'.' if !seen_point => seen_point = true,
            _ => return field.parse().ok(),
        }
    }
    if count == 0 || mantissa >= 1 << 53 || fraction_digits >= EXACT_POWERS_OF_TEN.len() {
        return field.parse().ok();
    }
    let value = mantissa as f64 / EXACT_POWERS_OF_TEN[fraction_digits];
    Some(if negative { -value } else { value })
}

/// Reads a TUM trajectory file.
pub fn read_tum_trajectory(file: &Path) -> Result<Trajectory, DatasetError> {
    let text = std::fs::read_to_string(file)
        .map_err(|e| DatasetError::file(file, format!("cannot read: {e}")))?;
    parse_tum_trajectory(file, &text)
}

/// Formats one TUM line (timestamps with 6 decimals as TUM does, poses with 9).
pub fn tum_line(t: f64, p: &Pose3) -> String {
    let q = p.rotation.quaternion();
    let tr = p.translation.vector;
    format!(
        "{t:.6} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9}",
        tr.x, tr.y, tr.z, q.i, q.j, q.k, q.w
    )
}

/// Writes a TUM trajectory file, with a header comment.
pub fn write_tum_trajectory(
    file: &Path,
    traj: &Trajectory,
    header: &str,
) -> Result<(), DatasetError> {
    let err = |e: std::io::Error| DatasetError::file(file, format!("cannot write: {e}"));
    let mut out = std::io::BufWriter::new(std::fs::File::create(file).map_err(err)?);
    for h in header.lines() {
        writeln!(out, "# {h}").map_err(err)?;
    }
    writeln!(out, "# timestamp tx ty tz qx qy qz qw").map_err(err)?;
    for (t, p) in traj.stamps.iter().zip(&traj.poses) {
        writeln!(out, "{}", tum_line(*t, p)).map_err(err)?;
    }
    out.flush().map_err(err)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{pose3_from_pose2, Pose2};

    #[test]
    fn round_trips_through_text() {
        let mut t = Trajectory::default();
        for k in 0..20 {
            t.push(
                100.0 + k as f64 * 0.05,
                pose3_from_pose2(&Pose2::new(k as f64 * 0.1, -0.2 * k as f64, 0.3 * k as f64)),
            );
        }
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("t.tum");
        write_tum_trajectory(&f, &t, "test").unwrap();
        let back = read_tum_trajectory(&f).unwrap();
        assert_eq!(back.len(), 20);
        for (a, b) in t.poses.iter().zip(&back.poses) {
            assert!((a.translation.vector - b.translation.vector).norm() < 1e-8);
            assert!(a.rotation.angle_to(&b.rotation) < 1e-8);
        }
    }

    #[test]
    fn malformed_lines_name_the_line() {
        let f = Path::new("gt.txt");
        let e = parse_tum_trajectory(f, "# c\n1 0 0 0 0 0 0 1\n2 0 0 0 0 0 1\n").unwrap_err();
        assert!(
            e.to_string().starts_with("gt.txt:3: expected 8 fields"),
            "{e}"
        );
        let e = parse_tum_trajectory(f, "1 0 0 0 0 0 0 1\n2 0 x 0 0 0 0 1\n").unwrap_err();
        assert!(e.to_string().starts_with("gt.txt:2: field 3 `x`"), "{e}");
        let e = parse_tum_trajectory(f, "1 0 0 0 0 0 0 1\n1 0 0 0 0 0 0 1\n").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("gt.txt:2: timestamp 1 does not increase"),
            "{e}"
        );
        let e = parse_tum_trajectory(f, "1 0 0 0 0 0 0 0\n").unwrap_err();
        assert!(e.to_string().contains("zero quaternion"), "{e}");
        let e = parse_tum_trajectory(f, "nan 0 0 0 0 0 0 1\n").unwrap_err();
        assert!(e.to_string().contains("not finite"), "{e}");
    }

    /// The fast path must round every decimal exactly as `str::parse` does: the numbers ATE
    /// reports are compared with evo's to the last printed digit.
    #[test]
    fn decimals_parse_to_the_same_bits_as_the_standard_parser() {
        let fixed = [
            "0",
            "-0",
            "-0.0000",
            "+1.5",
            "1.",
            ".5",
            "1311868164.363181",
            "1311868164.3632",
            "0.1",
            "0.3",
            "9007199254740991",
            "9007199254740993",
            "0.30000000000000004",
            "123456789012345678901234",
            "1e5",
            "-2.5E-3",
            "nan",
            "inf",
            "-",
            ".",
            "",
            "1..2",
            "1.2.3",
            "0x10",
            "00000000000000000000001.5",
            "0.0000000000000000000001",
            "0.00000000000000000000001",
        ];
        for f in fixed {
            let ours = parse_decimal(f).map(f64::to_bits);
            let std = f.parse::<f64>().ok().map(f64::to_bits);
            assert_eq!(ours, std, "`{f}`");
        }
    }

    proptest::proptest! {
        #[test]
        fn random_decimals_parse_to_the_same_bits(
            negative in proptest::bool::ANY,
            whole in 0u64..10_000_000_000,
            fraction in "[0-9]{0,12}",
        ) {
            let f = format!("{}{whole}.{fraction}", if negative { "-" } else { "" });
            let ours = parse_decimal(&f).map(f64::to_bits);
            proptest::prop_assert_eq!(ours, f.parse::<f64>().ok().map(f64::to_bits), "`{}`", f);
        }
    }

    #[test]
    fn fields_split_at_spaces_tabs_and_commas() {
        let mut out = [""; 3];
        assert_eq!(split_fields("a, b\tc  d", &mut out), 4);
        assert_eq!(out, ["a", "b", "c"]);
        assert_eq!(split_fields(" ,, ", &mut out), 0);
        // Non-ASCII whitespace separates too (such lines leave the one-pass reading).
        assert_eq!(split_fields("1\u{a0}2", &mut out), 2);
        assert_eq!(out[..2], ["1", "2"]);
    }

    proptest::proptest! {
        /// The one-pass reading of a plain line gives the general reading's numbers, bit for bit,
        /// whatever the separators; lines it does not take are left to the general reading.
        #[test]
        fn plain_lines_read_as_the_general_reading_reads_them(
            values in proptest::collection::vec((proptest::bool::ANY, 0u64..100_000, "[0-9]{0,9}"), 7..10),
            separators in proptest::collection::vec("[ \t,]{1,3}", 10),
        ) {
            let mut line = String::new();
            for (k, (negative, whole, fraction)) in values.iter().enumerate() {
                line.push_str(&separators[k]);
                line.push_str(&format!("{}{whole}.{fraction}", if *negative { "-" } else { "" }));
            }
            let general = general_line(Path::new("f"), 1, &line).ok();
            let plain = plain_line(line.as_bytes());
            proptest::prop_assert_eq!(plain.is_some(), values.len() == 8);
            proptest::prop_assert_eq!(plain.map(|v| v.map(f64::to_bits)), general.map(|v| v.map(f64::to_bits)));
        }
    }

    #[test]
    fn lines_the_one_pass_does_not_take_are_read_or_refused_by_the_general_reading() {
        for line in [
            "1e3 0 0 0 0 0 0 1",
            "1 0 0 0 nan 0 0 1",
            "1 0 0 0 0 0 0",
            "1 0 0 0 0 0 0 1 2",
            "1 x 0 0 0 0 0 1",
        ] {
            assert_eq!(plain_line(line.as_bytes()), None, "{line}");
        }
        assert_eq!(
            general_line(Path::new("f"), 1, "1e3 0 0 0 0 0 0 1").unwrap()[0],
            1000.0
        );
        let f = Path::new("gt.txt");
        let e = parse_tum_trajectory(f, "1 2e6 0 0 0 0 0 1\n").unwrap_err();
        assert!(e.to_string().contains("field 2 `2e6` is beyond"), "{e}");
        let e = parse_tum_trajectory(f, "1 2000000.5 0 0 0 0 0 1\n").unwrap_err();
        assert!(
            e.to_string().contains("field 2 `2000000.5` is beyond"),
            "{e}"
        );
        let (t, order) = parse_tum_as_recorded(f, "2,0,0,0,0,0,0,1\r\n1\t0 0 0 0 0 0 1\n").unwrap();
        assert_eq!((t.stamps.clone(), order.backwards), (vec![2.0, 1.0], 1));
    }
}
