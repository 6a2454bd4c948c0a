//! What the integration tests share, written once: the presets, the joint names, the
//! modes, temporary directories, the rosbag2 fixture, URDF number lists, and the lock of
//! RustDDS's process-wide settings.
//!
//! Every test binary (`tests/<area>/main.rs`, found by cargo, and `tests/no_alloc.rs`)
//! includes this module and uses a part of it, hence `dead_code` allowed here. A new test
//! file is a module of its area's `main.rs`: a new `tests/*.rs` or `tests/<dir>/main.rs`
//! is one more binary to link.
#![allow(dead_code)]

use std::ffi::OsStr;
use std::ops::Deref;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{PoisonError, RwLock, RwLockReadGuard, RwLockWriteGuard};

use rpp_control::model::ModelParams;

/// The physical arm (`ModelParams::preset("physical")`).
pub fn physical() -> ModelParams {
    ModelParams::preset("physical").unwrap()
}

/// The paper's arm (`ModelParams::preset("paper")`).
pub fn paper() -> ModelParams {
    ModelParams::preset("paper").unwrap()
}

/// The arm's joint names, in order, as the nodes expect them on the bus.
pub fn joints() -> [String; 3] {
    ["theta1".into(), "d2".into(), "d3".into()]
}

/// Every controller mode, as `mode` names it (and `launch_scripts/config/tuned_<mode>.yaml`).
pub const MODES: [&str; 6] = ["pd", "fuzzy_pd", "fuzzy_pid", "robust", "adaptive", "fuzzy_direct"];

/// The whitespace-separated numbers of a URDF attribute (`xyz="0 0 0.5"`).
pub fn floats(s: &str) -> Vec<f64> {
    s.split_whitespace().map(|v| v.parse().unwrap()).collect()
}

/// The rosbag2 (Jazzy) MCAP fixture: `tests/fixtures/rosbag2-jazzy-mcap`, or
/// `RPP_ROSBAG2_FIXTURE`.
pub fn fixture_dir() -> PathBuf {
    let dir = std::env::var_os("RPP_ROSBAG2_FIXTURE")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/rosbag2-jazzy-mcap"));
    assert!(
        dir.join("metadata.yaml").is_file(),
        "rosbag2 fixture not found at {} (set RPP_ROSBAG2_FIXTURE)",
        dir.display()
    );
    dir
}

/// A fresh, empty directory under the system temp dir (see [`tmpdir`]); removed on drop,
/// kept when the test fails (to look at what it wrote). Derefs to its `Path`.
pub struct TempDir(PathBuf);

/// A fresh, empty directory `rpp_test_<tag>_<pid>_<n>`: unique in the test binary (its
/// tests share one process id), whatever the tag.
pub fn tmpdir(tag: &str) -> TempDir {
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("rpp_test_{tag}_{}_{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    TempDir(dir)
}

impl TempDir {
    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for TempDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<OsStr> for TempDir {
    fn as_ref(&self) -> &OsStr {
        self.0.as_os_str()
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// RustDDS has process-wide settings (`set_receive_coalescing`) that change every
/// participant of the process, and the tests of a binary share one process: a test that
/// changes one, or needs the bus to itself, holds [`dds_exclusive`]; every other test that
/// opens DDS participants holds [`dds_shared`] for as long as they live.
static DDS: RwLock<()> = RwLock::new(());

/// See [`DDS`]: many tests at once, none while a [`dds_exclusive`] one runs.
pub fn dds_shared() -> RwLockReadGuard<'static, ()> {
    DDS.read().unwrap_or_else(PoisonError::into_inner)
}

/// See [`DDS`]: the only test with DDS participants while it is held.
pub fn dds_exclusive() -> RwLockWriteGuard<'static, ()> {
    DDS.write().unwrap_or_else(PoisonError::into_inner)
}
