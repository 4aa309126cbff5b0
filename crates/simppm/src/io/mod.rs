//! Files: image formats ([`image`]: EXR and PNG), how every input is read
//! ([`input`]: regular files only, each bounded by a cap for its format)
//! and the rules every output follows ([`output`]: never over an input,
//! only over a regular file, written whole or not at all, one writer at a
//! time).

pub mod image;
pub mod input;
pub mod output;
