//! Compiles the C++ ORB-SLAM2 core in `cpp/` with one set of flags and links
//! Debian's OpenCV 4.6, Eigen 3.4 and Ceres 2.1.
//!
//! One flag set for every translation unit matters: ORB-SLAM2 users lose days to
//! Eigen alignment crashes caused by a core and an optimiser built with different
//! vectorisation flags. When a system library is missing, the build stops with a
//! single line naming the Debian package to install.

use std::path::{Path, PathBuf};

const EIGEN_INCLUDE: &str = "/usr/include/eigen3";
const CERES_HEADER: &str = "/usr/include/ceres/ceres.h";

fn fail(what: &str, package: &str) -> ! {
    eprintln!("error: {what} not found: install it with `sudo apt-get install {package}` (or run `make setup`)");
    std::process::exit(1);
}

fn cpp_sources(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<_> = entries.flatten().map(|e| e.path()).collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            cpp_sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "cc") {
            out.push(path);
        }
    }
}

fn main() {
    let opencv = pkg_config::Config::new()
        .cargo_metadata(true)
        .probe("opencv4")
        .unwrap_or_else(|_| fail("OpenCV 4 (pkg-config opencv4)", "libopencv-dev"));
    if !Path::new(EIGEN_INCLUDE).join("Eigen/Core").exists() {
        fail("Eigen 3 headers", "libeigen3-dev");
    }
    if !Path::new(CERES_HEADER).exists() {
        fail("Ceres Solver headers", "libceres-dev");
    }

    let mut sources = Vec::new();
    cpp_sources(Path::new("cpp"), &mut sources);

    // Every file in src/bridge/ but mod.rs holds one #[cxx::bridge].
    let mut bridges: Vec<PathBuf> = std::fs::read_dir("src/bridge")
        .map(|d| d.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    bridges.retain(|p| p.extension().is_some_and(|e| e == "rs") && !p.ends_with("mod.rs"));
    bridges.sort();

    let mut build = cxx_build::bridges(&bridges);
    build
        .files(&sources)
        .include("cpp")
        .std("c++17")
        .flag("-isystem")
        .flag(EIGEN_INCLUDE)
        .flag_if_supported("-Wno-unused-parameter")
        .flag_if_supported("-Wno-deprecated-enum-enum-conversion")
        .flag_if_supported("-Wno-class-memaccess")
        .opt_level(2)
        .define("GLOG_NO_ABBREVIATED_SEVERITIES", None);
    for inc in &opencv.include_paths {
        build.flag("-isystem").flag(inc.to_string_lossy().as_ref());
    }
    if std::env::var_os("CARGO_FEATURE_NATIVE").is_some() {
        build.flag("-march=native");
    }
    for f in sanitizer_flags() {
        build.flag(f);
    }
    build.compile("sfgslam_core");
    // The binaries link the sanitizers' runtimes (rustc links with -nodefaultlibs, so
    // -fsanitize does not add them); scripts/sanitize.sh preloads them, as they must come
    // first in the load order.
    for lib in sanitizer_runtimes() {
        println!("cargo:rustc-link-lib=dylib={lib}");
    }

    println!("cargo:rustc-link-lib=ceres");
    println!("cargo:rustc-link-lib=glog");
    println!("cargo:rustc-link-lib=gflags");
    println!("cargo:rerun-if-changed=src/bridge");
    for b in &bridges {
        println!("cargo:rerun-if-changed={}", b.display());
    }
    println!("cargo:rerun-if-changed=cpp");
    for src in &sources {
        println!("cargo:rerun-if-changed={}", src.display());
    }
    let mut headers = Vec::new();
    collect_headers(Path::new("cpp"), &mut headers);
    for h in headers {
        println!("cargo:rerun-if-changed={}", h.display());
    }
}

/// `SFGSLAM_SANITIZE=address` (AddressSanitizer with UndefinedBehaviorSanitizer) or
/// `thread` (ThreadSanitizer) instruments the C++ core, for `make sanitize`.
fn sanitizer() -> Option<&'static str> {
    println!("cargo:rerun-if-env-changed=SFGSLAM_SANITIZE");
    match std::env::var("SFGSLAM_SANITIZE").as_deref() {
        Err(_) | Ok("") => None,
        Ok("address") => Some("address"),
        Ok("thread") => Some("thread"),
        Ok(other) => {
            eprintln!("error: SFGSLAM_SANITIZE={other}: expected `address` or `thread`");
            std::process::exit(1);
        }
    }
}

fn sanitizer_flags() -> Vec<&'static str> {
    let check = match sanitizer() {
        None => return Vec::new(),
        Some("address") => "-fsanitize=address,undefined",
        Some(_) => "-fsanitize=thread",
    };
    vec!["-g", "-fno-omit-frame-pointer", check]
}

fn sanitizer_runtimes() -> &'static [&'static str] {
    match sanitizer() {
        None => &[],
        Some("address") => &["asan", "ubsan"],
        Some(_) => &["tsan"],
    }
}

fn collect_headers(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for path in entries.flatten().map(|e| e.path()) {
        if path.is_dir() {
            collect_headers(&path, out);
        } else if path.extension().is_some_and(|e| e == "h") {
            out.push(path);
        }
    }
}
