//! The module's exception classes and the library's errors as Python
//! exceptions: each carries the library error's message (its `Display`, what
//! the command line prints after `error:`).

use pyo3::exceptions::{PyException, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

/// The exception classes, in the order of [`Kind`].
static CLASSES: PyOnceLock<Vec<Py<PyType>>> = PyOnceLock::new();

/// Which exception class an error raises.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kind {
    /// `simppm.Error`, the base of all the others.
    Base,
    /// `simppm.SceneError`: a scene file is malformed or lights nothing.
    Scene,
    /// `simppm.SettingsError` (also a `ValueError`): a setting out of range.
    Settings,
    /// `simppm.StateError`: a render state is malformed or from another render.
    State,
    /// `simppm.ImageError`: an image could not be read or written.
    Image,
    /// `simppm.OutputError`: an output that must not or cannot be written.
    Output,
    /// `simppm.IoError` (also an `OSError`): a file could not be read or written.
    Io,
    /// `simppm.VulkanError`: the Vulkan search failed and no fallback is allowed.
    Vulkan,
}

/// Each class: its kind, name and docstring (the bases: `Exception` for
/// `Error`, `Error` for the others, and `ValueError` or `OSError` as noted).
const TABLE: [(Kind, &str, &str); 8] = [
    (
        Kind::Base,
        "Error",
        "Base class of every error of the simppm library.",
    ),
    (
        Kind::Scene,
        "SceneError",
        "A scene file is malformed, or its scene lights nothing.",
    ),
    (
        Kind::Settings,
        "SettingsError",
        "A render setting is out of range (also a ValueError).",
    ),
    (
        Kind::State,
        "StateError",
        "A render state is malformed or comes from another render.",
    ),
    (
        Kind::Image,
        "ImageError",
        "An image could not be read or written.",
    ),
    (
        Kind::Output,
        "OutputError",
        "An output path that cannot or must not be written (an input of the render, a directory, a file \
         another live render is writing).",
    ),
    (
        Kind::Io,
        "IoError",
        "A file could not be read or written, or is not a regular file (also an OSError).",
    ),
    (
        Kind::Vulkan,
        "VulkanError",
        "The Vulkan search failed and SIMPPM_REQUIRE_VULKAN=1 forbids the CPU fallback.",
    ),
];

/// Creates the classes (once) and adds them to the module.
pub(crate) fn add_classes(module: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = module.py();
    for (kind, name, _) in TABLE {
        module.add(name, class(py, kind)?)?;
    }
    Ok(())
}

fn classes(py: Python<'_>) -> PyResult<&Vec<Py<PyType>>> {
    CLASSES.get_or_try_init(py, || {
        // `type(name, bases, namespace)`: classes with two bases (an
        // `IoError` is also an `OSError`), which `create_exception!` cannot make.
        let make = |name: &str, bases: Vec<Bound<'_, PyType>>, doc: &str| -> PyResult<Py<PyType>> {
            let namespace = PyDict::new(py);
            namespace.set_item("__module__", "simppm")?;
            namespace.set_item("__doc__", doc)?;
            if bases.iter().any(|b| b.is(py.get_type::<PyOSError>())) {
                // The message alone, as for the others (OSError's own
                // `__str__` would show `[Errno 2] None: 'path'` once errno
                // and filename are set).
                let str_of_exception = py
                    .get_type::<pyo3::exceptions::PyBaseException>()
                    .getattr("__str__")?;
                namespace.set_item("__str__", str_of_exception)?;
            }
            let bases = PyTuple::new(py, bases)?;
            let class = py.get_type::<PyType>().call1((name, bases, namespace))?;
            Ok(class.cast_into::<PyType>()?.unbind())
        };
        let mut all: Vec<Py<PyType>> = Vec::with_capacity(TABLE.len());
        let (_, name, doc) = TABLE[0];
        let base = make(name, vec![py.get_type::<PyException>()], doc)?;
        all.push(base.clone_ref(py));
        for (kind, name, doc) in &TABLE[1..] {
            let mut bases = vec![base.bind(py).clone()];
            match kind {
                Kind::Settings => bases.push(py.get_type::<PyValueError>()),
                Kind::Io => bases.push(py.get_type::<PyOSError>()),
                _ => {}
            }
            all.push(make(name, bases, doc)?);
        }
        Ok(all)
    })
}

fn class(py: Python<'_>, kind: Kind) -> PyResult<Bound<'_, PyType>> {
    let index = TABLE.iter().position(|(k, _, _)| *k == kind).unwrap_or(0);
    Ok(classes(py)?[index].bind(py).clone())
}

/// An exception of class `kind` with `message`.
pub(crate) fn raise(py: Python<'_>, kind: Kind, message: impl Into<String>) -> PyErr {
    match class(py, kind) {
        Ok(class) => PyErr::from_type(class, message.into()),
        Err(e) => e,
    }
}

/// A setting the command line would refuse, with its message.
pub(crate) fn settings(py: Python<'_>, message: impl Into<String>) -> PyErr {
    raise(py, Kind::Settings, message)
}

/// The class a library error raises.
fn kind_of(e: &simppm::Error) -> Kind {
    use simppm::Error as E;
    match e {
        E::Io { .. } | E::Input { .. } => Kind::Io,
        E::SceneDescription { .. }
        | E::Obj { .. }
        | E::Gltf { .. }
        | E::Mtl { .. }
        | E::Geometry { .. }
        | E::NoLights { .. }
        | E::ZeroPowerLights { .. } => Kind::Scene,
        E::Settings(_) => Kind::Settings,
        E::State { .. } => Kind::State,
        E::Image { .. } => Kind::Image,
        E::Output { .. } => Kind::Output,
        E::Vulkan(_) => Kind::Vulkan,
        _ => Kind::Base,
    }
}

/// A library error as the Python exception of its class, with the message
/// the command line prints; an `IoError` also has `errno` and `filename`.
pub(crate) fn to_py(py: Python<'_>, e: simppm::Error) -> PyErr {
    let kind = kind_of(&e);
    let message = e.to_string();
    let make = || -> PyResult<PyErr> {
        let exception = class(py, kind)?.call1((message.clone(),))?;
        match &e {
            simppm::Error::Io { path, cause } => {
                exception.setattr("errno", cause.raw_os_error())?;
                exception.setattr("filename", path.display().to_string())?;
            }
            simppm::Error::Input { path, .. } => {
                exception.setattr("filename", path.display().to_string())?;
            }
            _ => {}
        }
        Ok(PyErr::from_value(exception))
    };
    make().unwrap_or_else(|err| err)
}

/// `Result<T, simppm::Error>` into a `PyResult`.
pub(crate) trait IntoPy<T> {
    /// The library's error as its Python exception.
    fn py(self, py: Python<'_>) -> PyResult<T>;
}

impl<T> IntoPy<T> for simppm::Result<T> {
    fn py(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|e| to_py(py, e))
    }
}
