//! ROS 1 bags and ROS 2 MCAP files: images (and joint states) from their topics.
//! (Being written: this placeholder refuses every bag.)

use std::path::{Path, PathBuf};

use crate::io::source::{BagInfo, FrameRef, FrameSource, InputKind, InputOptions};
use crate::io::SourceError;

/// A bag that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// Bag input is not built yet.
    #[error("{path}: bag input is not available in this build")]
    Unsupported {
        /// The file.
        path: PathBuf,
    },
}

/// The images of one topic of a bag.
#[derive(Debug)]
pub struct BagSource {
    size: (u32, u32),
}

impl BagSource {
    /// Opens `path` (a ROS 1 bag or an MCAP file, as `kind` says) for `options.image_topic`.
    ///
    /// # Errors
    /// [`BagError`] when the file or the topic cannot be read.
    pub fn open(path: &Path, _kind: InputKind, _options: &InputOptions) -> Result<BagSource, SourceError> {
        Err(BagError::Unsupported { path: path.to_path_buf() }.into())
    }
}

impl FrameSource for BagSource {
    fn len_hint(&self) -> Option<usize> {
        None
    }

    fn frame_size(&self) -> (u32, u32) {
        self.size
    }

    fn next_batch(&mut self, _max: usize) -> Result<Vec<FrameRef>, SourceError> {
        Ok(Vec::new())
    }
}

/// The bag's topics.
///
/// # Errors
/// [`BagError`] when the file cannot be read.
pub fn inspect(path: &Path, _kind: InputKind) -> Result<BagInfo, SourceError> {
    Err(BagError::Unsupported { path: path.to_path_buf() }.into())
}

/// The joint states of `joint_topic` as a joint log on the images' clock: the same time origin
/// as [`BagSource`]'s frames of `options.image_topic`, so `clock_offset_s` is 0 unless the config
/// says otherwise. Joints are matched to `chain_joints` (the robot's joint names, chain order)
/// by name where the messages carry names, else taken in `params.names` or message order.
///
/// # Errors
/// [`BagError`] when the topic is missing, of another type, or holds no usable sample.
pub fn joint_log(
    path: &Path,
    _kind: InputKind,
    _options: &InputOptions,
    _joint_topic: &str,
    _params: &crate::kinematics::joints::JointParams,
    _chain_joints: &[&str],
) -> Result<crate::kinematics::joints::JointLog, SourceError> {
    Err(BagError::Unsupported { path: path.to_path_buf() }.into())
}
