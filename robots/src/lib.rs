//! # kle3-robots
//!
//! Robot plants for kle3: URDF → rigid-body model (Model/Data split as in Pinocchio), spatial
//! algebra and the RNEA/CRBA/ABA algorithms generic over the scalar (dual numbers give exact
//! Jacobians), a [`RigidBodyPlant`], and the closed-form cart double pendulum.

// Index loops mirror the subscripts of the equations they implement.
#![allow(clippy::needless_range_loop)]

pub mod aba;
pub mod cart_double_pendulum;
pub mod config;
pub mod contact;
pub mod crba;
pub mod data;
pub mod kinematics;
pub mod model;
pub mod quadrotor;
pub mod rigid_body_plant;
pub mod rnea;
pub mod rnea_derivatives;
pub mod spatial;
pub mod spd;
pub mod urdf;
pub mod urdf_text;
pub mod urdf_xml;
mod workspace_pool;

pub use aba::aba;
pub use cart_double_pendulum::{CartDoublePendulum, CartDoublePendulumParams};
pub use config::{ConfigError, ContactConfig, RobotConfig};
pub use contact::{ContactParams, ContactPoint};
pub use crba::crba;
pub use data::Data;
pub use model::{Body, JointKind, JointLimits, Model, ModelBuilder};
pub use quadrotor::{minimal_error, Quadrotor, QuadrotorError, QuadrotorLqr, ThrusterConfig};
pub use rigid_body_plant::{RigidBodyPlant, RobotError};
pub use rnea::rnea;
pub use rnea_derivatives::{rnea_derivatives, RneaDerivativesData};
pub use urdf::{
    load_rigid_body, load_urdf, parse_urdf, parse_urdf_fixed, parse_urdf_floating, parse_urdf_with,
    LoadOptions, Loaded, RigidBodyUrdf, UrdfError,
};
pub use urdf_text::read_urdf_text;

/// The folder of the shipped robot files (`robots/urdf/`).
pub fn urdf_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("urdf")
}
