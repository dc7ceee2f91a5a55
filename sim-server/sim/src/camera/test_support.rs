//! Test fixtures shared by the camera tests: a camera on either chain, and robot bases.

use super::{BasePose, Camera, CameraChain, CameraConfig};

/// Both kinematic chains, to run a test on each.
pub(super) const CHAINS: [CameraChain; 2] = [CameraChain::WolfgangUrdf, CameraChain::PointCamera];

/// The default camera on `chain`.
pub(super) fn camera(chain: CameraChain) -> Camera {
    Camera::new(&CameraConfig {
        chain,
        ..CameraConfig::default()
    })
}

/// A level robot base at (`x_m`, `y_m`) facing +x.
pub(super) fn base_at(x_m: f64, y_m: f64) -> BasePose {
    BasePose {
        x_m,
        y_m,
        ..BasePose::default()
    }
}
