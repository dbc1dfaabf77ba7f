//! Shared by the integration tests: builds the plugin crates (cargo invoked from the test, same
//! profile as the test binary) so that configs naming them find them beside the executables.
#![allow(dead_code)]

use std::path::PathBuf;
use std::sync::Once;

static BUILD: Once = Once::new();

/// The target/<profile> folder of this test binary.
pub fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.parent().unwrap().parent().unwrap().to_path_buf() // target/<profile>/deps/<test> → target/<profile>
}

/// Builds every plugin crate once per test binary.
pub fn build_plugins() {
    BUILD.call_once(|| {
        let profile = profile_dir()
            .file_name()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        let mut cmd = std::process::Command::new(env!("CARGO"));
        cmd.current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["build", "-q"]);
        for p in [
            "kle3-plugin-planar-quadrotor",
            "kle3-plugin-fisher-information",
            "kle3-plugin-test-fixtures",
            "kle3-plugin-abi-mismatch",
            "kle3-plugin-template",
        ] {
            cmd.args(["-p", p]);
        }
        if profile == "release" {
            cmd.arg("--release");
        }
        let status = cmd.status().expect("cargo runs");
        assert!(status.success(), "building the plugins failed");
    });
}

/// Path of a built plugin library.
pub fn plugin_path(name: &str) -> PathBuf {
    profile_dir().join(format!(
        "{}{name}{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    ))
}
