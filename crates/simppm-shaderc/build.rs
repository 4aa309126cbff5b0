//! Completes the static shaderc that the workspace links, and stops the
//! build naming the packages to install when it is not there.
//!
//! `.cargo/config.toml` overrides `shaderc-sys`'s build script on Linux: it
//! links `libshaderc_combined.a` from `/usr/lib/<arch>-linux-gnu` and never
//! falls back to building shaderc from source (which needs cmake). This
//! script, which cargo runs before anything that links shaderc:
//!
//! - `SHADERC_LIB_DIR` or `VULKAN_SDK` set: puts that directory (the SDK's
//!   `lib/`) on the link path, where a complete `libshaderc_combined.a`
//!   must be; nothing else is added.
//! - Otherwise, on Linux: checks that `libshaderc_combined.a` and the glslang
//!   and SPIRV-Tools archives Debian's copy lacks are in
//!   `/usr/lib/<arch>-linux-gnu` (else `/usr/lib64`, else `/usr/lib`), and
//!   links the latter; if any is missing, the build stops with the packages
//!   to install.
//!
//! They are linked whole (`+whole-archive`, unbundled): rustc puts a
//! crate's native libraries right after its own rlib, which is before
//! `shaderc-sys`'s `libshaderc_combined.a` (this crate depends on it), so an
//! order-sensitive linker (GNU ld) would find nothing to take from them yet.
//! Whole archives are taken in full wherever they stand; `--gc-sections`
//! drops what is unused. Only the kernel build script and the layout test
//! link shaderc; the renderer does not.

use std::path::{Path, PathBuf};

const ARCHIVES: [&str; 8] = [
    "glslang",
    "MachineIndependent",
    "GenericCodeGen",
    "OSDependent",
    "OGLCompiler",
    "SPIRV",
    "SPIRV-Tools-opt",
    "SPIRV-Tools",
];

fn main() {
    println!("cargo:rerun-if-env-changed=SHADERC_LIB_DIR");
    println!("cargo:rerun-if-env-changed=VULKAN_SDK");
    let own = std::env::var_os("SHADERC_LIB_DIR")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("VULKAN_SDK").map(|sdk| PathBuf::from(sdk).join("lib")));
    if let Some(dir) = own {
        if !archive(&dir, "shaderc_combined").exists() {
            stop(&[archive(&dir, "shaderc_combined").display().to_string()]);
        }
        println!("cargo:rustc-link-search=native={}", dir.display());
        return;
    }
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() != Ok("linux") {
        return;
    }
    let arch = match std::env::var("CARGO_CFG_TARGET_ARCH").as_deref() {
        Ok("x86") => "i386".to_owned(),
        Ok(a) => a.to_owned(),
        Err(_) => "x86_64".to_owned(),
    };
    let dir = [
        format!("/usr/lib/{arch}-linux-gnu"),
        "/usr/lib64".into(),
        "/usr/lib".into(),
    ]
    .into_iter()
    .map(PathBuf::from)
    .find(|d| d.join("libshaderc_combined.a").exists())
    .unwrap_or_else(|| PathBuf::from(format!("/usr/lib/{arch}-linux-gnu")));
    let missing: Vec<String> = std::iter::once("shaderc_combined")
        .chain(ARCHIVES)
        .filter(|a| !archive(&dir, a).exists())
        .map(|a| archive(&dir, a).display().to_string())
        .collect();
    if !missing.is_empty() {
        stop(&missing);
    }
    println!("cargo:rustc-link-search=native={}", dir.display());
    for a in ARCHIVES {
        println!("cargo:rerun-if-changed={}", archive(&dir, a).display());
        println!("cargo:rustc-link-lib=static:+whole-archive,-bundle={a}");
    }
}

/// Ends the build with the missing archives and the packages that hold them.
fn stop(missing: &[String]) -> ! {
    eprintln!(
        "\n\nsimppm compiles its GLSL kernels with shaderc, linked statically with glslang and \
         SPIRV-Tools, but these are missing:\n  {}\n\nOn Debian or Ubuntu install them with\n  \
         sudo apt-get install build-essential libshaderc-dev glslang-dev spirv-tools\n\
         (./scripts/ensure-toolchain.sh installs everything simppm needs, the Vulkan loader and \
         Mesa's lavapipe driver included), or set SHADERC_LIB_DIR to a directory holding a \
         complete libshaderc_combined.a (VULKAN_SDK to a Vulkan SDK works too).\n",
        missing.join("\n  ")
    );
    std::process::exit(1);
}

fn archive(dir: &Path, name: &str) -> PathBuf {
    dir.join(format!("lib{name}.a"))
}
