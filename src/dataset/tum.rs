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
    let mut order = StampOrder::default();
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|s| !s.is_empty())
            .collect();
        if fields.len() != 8 {
            return Err(DatasetError::line(
                file,
                line_no,
                format!(
                    "expected 8 fields `timestamp tx ty tz qx qy qz qw`, found {}",
                    fields.len()
                ),
            ));
        }
        let mut v = [0.0; 8];
        for (k, f) in fields.iter().enumerate() {
            v[k] = f.parse::<f64>().map_err(|_| {
                DatasetError::line(
                    file,
                    line_no,
                    format!("field {} `{f}` is not a number", k + 1),
                )
            })?;
        }
        if !v[0].is_finite() {
            return Err(DatasetError::line(
                file,
                line_no,
                format!("timestamp `{}` is not finite", fields[0]),
            ));
        }
        if let Some(k) = (1..4).find(|&k| v[k].abs() > MAX_ABS_POSITION_M) {
            return Err(DatasetError::line(
                file,
                line_no,
                format!(
                    "field {} `{}` is beyond {MAX_ABS_POSITION_M:e} m: not a position",
                    k + 1,
                    fields[k]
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
                        fields[0]
                    ),
                ));
            }
        }
        traj.push(v[0], pose);
    }
    Ok((traj, order))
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
}
