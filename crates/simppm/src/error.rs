//! The renderer library's error type.

use std::path::PathBuf;

/// Everything the renderer library can fail with. Each variant names the file
/// involved where there is one.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be read or written.
    // The cause is in the message, not also a `source()`: printed with its
    // chain (`{:#}`), it would say the OS's words twice.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        cause: std::io::Error,
    },
    /// An input file that must not be read: not a regular file (a
    /// directory, FIFO, device or socket), or larger than its format may be.
    #[error("{path}: {message}")]
    Input {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The TOML scene description is malformed or has invalid values.
    #[error("{path}: {message}")]
    SceneDescription {
        /// The scene file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The OBJ file could not be parsed.
    #[error("{path}: cannot load OBJ: {message}")]
    Obj {
        /// The OBJ file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A glTF file could not be read or is malformed.
    #[error("{path}: cannot load glTF: {message}")]
    Gltf {
        /// The glTF file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The MTL file named by the OBJ's `mtllib` is missing or malformed.
    #[error("{path}: cannot load its material library: {message}")]
    Mtl {
        /// The OBJ file whose `mtllib` failed.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The geometry is unusable (non-finite coordinates, nothing to render).
    #[error("{path}: {message}")]
    Geometry {
        /// The OBJ file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The scene has no emissive triangle, so nothing can be lit.
    #[error("{path}: no light: no emissive triangle (give some material a positive `Ke`) and no [[light]] in the scene file: the scene would be black")]
    NoLights {
        /// The OBJ file.
        path: PathBuf,
    },
    /// The scene has lights, but every one of them emits nothing, so the
    /// image would be black as with none.
    #[error(
        "{scene}: no light: every light of the scene has zero power (an emission of 0, a light of \
             intensity 0, an environment of scale 0 or an all-black map): the scene would be black"
    )]
    ZeroPowerLights {
        /// The scene, as [`crate::Scene::source`] names it.
        scene: String,
    },
    /// An output path that cannot or must not be written (an input of the
    /// command, another output, a directory, an unwritable place, a file
    /// another live render is writing).
    #[error("{path}: {message}")]
    Output {
        /// The output.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A render setting is out of range.
    #[error("invalid setting: {0}")]
    Settings(String),
    /// An image could not be read or written.
    #[error("{path}: {message}")]
    Image {
        /// The image file.
        path: PathBuf,
        /// What the encoder said.
        message: String,
    },
    /// A render state is malformed or does not fit this render.
    #[error("{path}: {message}")]
    State {
        /// The state file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A pass dump is malformed.
    #[error("{path}: not a valid pass dump: {message}")]
    Dump {
        /// The dump file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The tev image viewer named by `--display-server` could not be
    /// reached or stopped listening.
    #[error("display server {address}: {message}")]
    Display {
        /// `HOST:PORT` as given.
        address: String,
        /// What went wrong.
        message: String,
    },
    /// The Vulkan search failed and the CPU fallback is not allowed.
    #[error("Vulkan search: {0}")]
    Vulkan(String),
}

/// Result with this crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// An I/O error on the file `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            cause: source,
        }
    }
}
