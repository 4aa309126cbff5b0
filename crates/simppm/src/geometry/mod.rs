//! Geometry: triangles and ray hits, the bounding volume hierarchy that
//! intersects rays with them, and shading frames.

pub mod bvh;
pub mod frame;
pub mod hit;

pub use frame::Frame;
pub use hit::{SurfaceHit, Triangle};
