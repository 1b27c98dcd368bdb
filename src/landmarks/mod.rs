//! AprilTag landmarks: the tag bitmaps of the apriltag C library (for the simulator's renderer)
//! and the detection front-end that turns RGB (and depth) frames into range-bearing
//! observations in the walker frame (docs/LANDMARKS.md).

mod bitmap;
mod detect;
mod frontend;
mod image_file;
mod noise;
mod pjpeg_guard;
mod regions;

pub use bitmap::{tag_bitmap, TagBitmap, TagFamily};
pub use detect::{
    rgb_to_gray, rgb_to_gray_into, rgb_to_gray_regions_into, GrayImage, GrayView, Region,
    TagDetection, TagDetector, TagPose, MIN_IMAGE_SIDE_PX,
};
pub use frontend::{
    screen, walker_range_bearing, FrameTags, RejectedTag, Rejection, RejectionCounts, SearchCounts,
    TagFrontEnd,
};
pub use image_file::read_gray_image;
pub use noise::MeasurementNoise;
pub use regions::{
    merge_regions, RegionPlan, RegionPlanner, TagForecast, TagPrior, UNSEEN_FORESHORTENING,
};

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LandmarkError {
    #[error("tag family {family} has {count} codes; id {id} is not one of them")]
    NoSuchId {
        family: TagFamily,
        id: u32,
        count: u32,
    },
    #[error("the apriltag library could not create family {0}")]
    FamilyUnavailable(TagFamily),
    #[error("unknown tag family `{name}`; expected one of {accepted}")]
    UnknownFamily { name: String, accepted: String },
    #[error("{0}")]
    Config(String),
    #[error("the apriltag detector could not be created: {0}")]
    Detector(String),
    #[error("{}: {reason}", path.display())]
    ImageFile {
        path: std::path::PathBuf,
        reason: String,
    },
    #[error("unusable image: {reason}")]
    BadImage { reason: String },
}
