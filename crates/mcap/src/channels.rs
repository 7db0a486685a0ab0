//! The channel table: every topic a log or the live view carries, with its schema.
//!
//! | topic | schema | what |
//! | --- | --- | --- |
//! | `/scene/installation` | `foxglove.SceneUpdate` | microphones (blue) and reference senders (yellow) as spheres with their names; the microphones' names in order as the entity's metadata `microphones` (a JSON array) |
//! | `/scene/rays` | `foxglove.SceneUpdate` | per sample, the rays sender to microphone coloured by the channel's status |
//! | `/scene/robot` | `foxglove.SceneUpdate` | the arm's joint positions joined by lines: the true arm (simulations), the nominal kinematics at the joints file's values (tracking with joints), the poses (robot calibration) |
//! | `/scene/ellipsoid` | `foxglove.SceneUpdate` | the 3-sigma ellipsoid of the estimate's error covariance |
//! | `/estimate/pose` | `foxglove.PoseInFrame` | the estimate |
//! | `/truth/pose` | `foxglove.PoseInFrame` | the true position (simulations) |
//! | `/desired/pose` | `foxglove.PoseInFrame` | the desired position (simulations) |
//! | `/desired/path` | `foxglove.PosesInFrame` | the whole desired path, once at the start |
//! | `/estimate/path` | `foxglove.PosesInFrame` | the calibration rows' positions, once (calibrate-robot) |
//! | `/plot/estimate` | `ultrapose.Estimate` | position, standard deviations, NIS |
//! | `/plot/errors` | `ultrapose.Errors` | per-axis errors |
//! | `/plot/channels` | `ultrapose.Channels` | per-channel status, innovation `nu` (s) and its predicted STD `sqrt(S)` (s), in the order of `/scene/installation`'s `microphones` |
//! | `/plot/atmosphere` | `ultrapose.Atmosphere` | `n_r`, `n_grad`, temperature |
//! | `/log` | `foxglove.Log` | warnings, fault windows, the summary's text |
//! | `/summary` | `ultrapose.Summary` | the run's summary as JSON, once at the end |
//!
//! Everything is in the frame `base` (the robot's base frame, Craig's PUMA frame at the
//! shoulder), in metres.

/// The frame every message is in.
pub const FRAME: &str = "base";

/// A channel of the table above.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Channel {
    /// `/scene/installation`.
    Installation,
    /// `/scene/rays`.
    Rays,
    /// `/scene/robot`.
    Robot,
    /// `/scene/ellipsoid`.
    Ellipsoid,
    /// `/estimate/pose`.
    Estimate,
    /// `/truth/pose`.
    Truth,
    /// `/desired/pose`.
    Desired,
    /// `/desired/path`.
    DesiredPath,
    /// `/estimate/path`.
    EstimatePath,
    /// `/plot/estimate`.
    PlotEstimate,
    /// `/plot/errors`.
    PlotErrors,
    /// `/plot/channels`.
    PlotChannels,
    /// `/plot/atmosphere`.
    PlotAtmosphere,
    /// `/log`.
    Log,
    /// `/summary`.
    Summary,
}

impl Channel {
    /// Every channel, in table order (its index is [`Channel::index`]).
    pub const ALL: [Channel; 15] = [
        Self::Installation,
        Self::Rays,
        Self::Robot,
        Self::Ellipsoid,
        Self::Estimate,
        Self::Truth,
        Self::Desired,
        Self::DesiredPath,
        Self::EstimatePath,
        Self::PlotEstimate,
        Self::PlotErrors,
        Self::PlotChannels,
        Self::PlotAtmosphere,
        Self::Log,
        Self::Summary,
    ];

    /// Position in [`Channel::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }

    /// The topic.
    pub fn topic(self) -> &'static str {
        match self {
            Self::Installation => "/scene/installation",
            Self::Rays => "/scene/rays",
            Self::Robot => "/scene/robot",
            Self::Ellipsoid => "/scene/ellipsoid",
            Self::Estimate => "/estimate/pose",
            Self::Truth => "/truth/pose",
            Self::Desired => "/desired/pose",
            Self::DesiredPath => "/desired/path",
            Self::EstimatePath => "/estimate/path",
            Self::PlotEstimate => "/plot/estimate",
            Self::PlotErrors => "/plot/errors",
            Self::PlotChannels => "/plot/channels",
            Self::PlotAtmosphere => "/plot/atmosphere",
            Self::Log => "/log",
            Self::Summary => "/summary",
        }
    }

    /// The schema's name (`foxglove.*` for the well-known ones).
    pub fn schema_name(self) -> &'static str {
        match self {
            Self::Installation | Self::Rays | Self::Robot | Self::Ellipsoid => {
                "foxglove.SceneUpdate"
            }
            Self::Estimate | Self::Truth | Self::Desired => "foxglove.PoseInFrame",
            Self::DesiredPath | Self::EstimatePath => "foxglove.PosesInFrame",
            Self::PlotEstimate => "ultrapose.Estimate",
            Self::PlotErrors => "ultrapose.Errors",
            Self::PlotChannels => "ultrapose.Channels",
            Self::PlotAtmosphere => "ultrapose.Atmosphere",
            Self::Log => "foxglove.Log",
            Self::Summary => "ultrapose.Summary",
        }
    }

    /// The channel of `topic`.
    pub fn from_topic(topic: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.topic() == topic)
    }
}

/// Message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "json";
/// Schema encoding of every channel.
pub const SCHEMA_ENCODING: &str = "jsonschema";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indices_follow_the_table_and_topics_are_unique() {
        for (i, c) in Channel::ALL.iter().enumerate() {
            assert_eq!(c.index(), i);
            assert_eq!(Channel::from_topic(c.topic()), Some(*c));
        }
        assert_eq!(Channel::from_topic("/nothing"), None);
    }
}
