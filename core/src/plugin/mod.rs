//! Plugins: dynamically loaded libraries (cdylib) that add plants, importance measures,
//! equilibrium policies, task costs and learners.
//!
//! Rust trait objects are not a stable ABI, so everything that crosses the library boundary is
//! `#[repr(C)]` data and `extern "C"` functions ([`abi`]): a header (ABI version, kle3-core
//! version, rustc version, plugin name) and tables of entries, each a name, a parameter
//! description, a factory taking JSON parameters and returning an opaque object, and a vtable
//! over that object. The [`export_plugin!`](crate::export_plugin) macro generates all of it from
//! ordinary Rust types implementing a role trait ([`Plant`](crate::Plant), [`PluginMeasure`],
//! [`EquilibriumPolicy`](crate::EquilibriumPolicy), [`TaskCost`](crate::TaskCost),
//! [`Learner`](crate::Learner)) plus [`FromParams`], through the wrappers of [`export`], each
//! call under `catch_unwind`, so a panic in a plugin becomes an error (a factory) or NaN (a
//! dynamics call), never an unwind across the boundary. The host side ([`load`] and the
//! `Plugin*` wrappers) keeps each library loaded while any object made from it lives. All
//! `unsafe` of kle3 lives in this folder; `docs/plugins.md` states the safety argument.

pub mod abi;
pub mod export;
mod export_macro;
mod host;
mod loader;

pub use abi::*;
pub use host::{
    PluginLearnerObject, PluginMeasureObject, PluginPlant, PluginPolicyObject, PluginTaskObject,
};
pub use loader::{
    load, LoadedPlugin, PluginError, PluginLearnerType, PluginMeasureType, PluginPlantType,
    PluginPolicyType, PluginTaskType, VersionMismatch, ROLES,
};
