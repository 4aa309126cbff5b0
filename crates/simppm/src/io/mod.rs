//! Files: image formats ([`image`]: EXR and PNG) and the rules every output
//! follows ([`output`]: never over an input, written whole or not at all,
//! one writer at a time).

pub mod image;
pub mod output;
