//! The [`shaderc`] crate, re-exported, with the native libraries it needs on
//! Debian and Ubuntu.
//!
//! Debian's `libshaderc.so.1` is underlinked (it leaves glslang and
//! SPIRV-Tools symbols undefined) and its `libshaderc_combined.a` holds
//! shaderc alone, so `shaderc-sys` cannot link either as packaged. With the
//! `prefer-static-linking` feature it links `libshaderc_combined.a`; this
//! crate's build script adds the static glslang, SPIRV and SPIRV-Tools
//! archives beside it, after every Rust library on the link line. Depending
//! on this crate instead of `shaderc` makes `cargo build` work on a fresh
//! clone with only the distribution's packages installed (see the build
//! script for the search rules and the message when they are missing).

pub use shaderc::*;
