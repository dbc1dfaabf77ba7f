//! Test fixture plugin built for another plugin ABI (999): the host must refuse it and name both
//! versions.

use kle3_core::plugin::{PluginHeader, CORE_VERSION_C, RUSTC_VERSION_C};

/// A header claiming ABI 999.
#[no_mangle]
pub extern "C" fn kle3_plugin_header() -> PluginHeader {
    PluginHeader {
        abi_version: 999,
        core_version: CORE_VERSION_C.as_ptr() as *const std::ffi::c_char,
        rustc_version: RUSTC_VERSION_C.as_ptr() as *const std::ffi::c_char,
        name: c"abi_mismatch".as_ptr(),
        plants: std::ptr::null(),
        n_plants: 0,
        measures: std::ptr::null(),
        n_measures: 0,
        policies: std::ptr::null(),
        n_policies: 0,
        tasks: std::ptr::null(),
        n_tasks: 0,
        learners: std::ptr::null(),
        n_learners: 0,
    }
}
