//! The camera each robot is filmed with: tracking its torso at gym's v2 `viewer_setup`
//! elevation (`mujoco/*.py` in gym 0.10.5: -20°), from the side so that the planar robots'
//! legs are apart, and closer than gym's half the model's extent (0.3-0.6 of it): the robot
//! fills the frame and fewer floor squares keep the clip small.

use crate::env::Robot;

/// A tracking camera's placement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraSetup {
    /// The body it tracks (1: the torso, the first body after the world).
    pub body: usize,
    /// Distance as a multiple of the model's extent (`model.stat.extent`).
    pub distance_of_extent: f64,
    /// Elevation in degrees (negative: from above).
    pub elevation: f64,
    /// Azimuth in degrees (90: from the robot's side, its +x to the right).
    pub azimuth: f64,
}

/// The camera for `robot`.
pub fn camera_for(robot: Robot) -> CameraSetup {
    let side = CameraSetup {
        body: 1,
        distance_of_extent: 0.3,
        elevation: -20.0,
        azimuth: 90.0,
    };
    match robot.short_name() {
        "Ant" => CameraSetup {
            distance_of_extent: 0.35,
            elevation: -30.0,
            azimuth: 120.0,
            ..side
        },
        "Humanoid" => CameraSetup {
            distance_of_extent: 0.6,
            ..side
        },
        _ => side,
    }
}
