//! Full validation of a dataset: the text checks of [`Dataset::open`] plus every image's PNG
//! header (size and bit depth), without decoding the pixel data.

use super::config::ImageSize;
use super::error::DatasetError;
use super::image::{check_depth_header, check_rgb_header, check_size, read_png_header};
use super::reader::{Dataset, StreamSummary};
use super::text::ImageEntry;
use std::path::Path;

/// What [`validate`] found in a valid dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidationReport {
    pub streams: Vec<StreamSummary>,
    /// First and last timestamp over all streams.
    pub time_span: Option<(f64, f64)>,
    /// Size of the rgb images (all equal), if there are any.
    pub rgb_size: Option<ImageSize>,
    /// Size of the depth images (all equal), if there are any.
    pub depth_size: Option<ImageSize>,
    /// How many image headers were read.
    pub images_checked: usize,
    /// Whether the dataset has a `dataset.toml`.
    pub has_config_file: bool,
}

/// Opens and fully checks the dataset in `dir`; the first problem is the error.
pub fn validate(dir: impl AsRef<Path>) -> Result<ValidationReport, DatasetError> {
    Dataset::open(dir)?.check_images()
}

/// Checks the headers of one image stream: the kind (via `check`) and that every image has the
/// declared size, or when none is declared, the size of the stream's first image.
fn check_stream(
    index_file: &Path,
    entries: &[ImageEntry],
    declared: Option<ImageSize>,
    check: fn(&super::image::PngHeader) -> Result<(), String>,
) -> Result<Option<ImageSize>, DatasetError> {
    let mut size = declared;
    for e in entries {
        let listed = |m: String| {
            DatasetError::file(
                &e.path,
                format!("{m} (listed at {}:{})", index_file.display(), e.line),
            )
        };
        let h = read_png_header(&e.path).map_err(|err| match err {
            DatasetError::File { message, .. } => listed(message),
            other => other,
        })?;
        check(&h).map_err(listed)?;
        match size {
            None => size = Some(h.size()),
            Some(_) => check_size(h.size(), size).map_err(|m| {
                if declared.is_some() {
                    listed(format!("{m} (dataset.toml [images])"))
                } else {
                    listed(format!("{m} like the first image of the stream"))
                }
            })?,
        }
    }
    Ok(if entries.is_empty() { None } else { size })
}

impl Dataset {
    /// Reads every image's PNG header and checks bit depth and size (see [`validate`]).
    pub fn check_images(&self) -> Result<ValidationReport, DatasetError> {
        use super::reader::Stream;
        let declared = self.config().images;
        let rgb_size = check_stream(
            &self.stream_file(Stream::Rgb),
            self.rgb_index(),
            declared,
            check_rgb_header,
        )?;
        let depth_size = check_stream(
            &self.stream_file(Stream::Depth),
            self.depth_index(),
            declared,
            check_depth_header,
        )?;
        Ok(ValidationReport {
            streams: self.summary(),
            time_span: self.time_span(),
            rgb_size,
            depth_size,
            images_checked: self.rgb_index().len() + self.depth_index().len(),
            has_config_file: self.has_config_file(),
        })
    }
}
