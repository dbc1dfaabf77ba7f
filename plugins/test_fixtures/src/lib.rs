//! Test fixture plugin: a plant type whose factory panics (the host must report it and go on).

use kle3_core::plugin::FromParams;
use kle3_core::{Bounds, Dims, Plant, Vector};

/// Never built: its factory panics.
pub struct Panicking(Dims, Bounds);

impl FromParams for Panicking {
    fn from_params(_: &serde_json::Value) -> Result<Self, String> {
        panic!("this factory always panics")
    }
}

impl Plant for Panicking {
    fn dims(&self) -> &Dims {
        &self.0
    }
    fn control_bounds(&self) -> &Bounds {
        &self.1
    }
    fn dynamics(&self, _: &Vector, _: &Vector, _: &mut Vector) {}
}

kle3_core::export_plugin!(
    name = "test_fixtures",
    plants = [("panicking_plant", "none", Panicking)],
    measures = []
);
