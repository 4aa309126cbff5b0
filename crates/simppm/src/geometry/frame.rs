//! The shading frame of a surface point.

use crate::sampling::basis;
use glam::Vec3;

/// The shading frame of a hit: `z` the shading normal (front side).
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    t: Vec3,
    b: Vec3,
    n: Vec3,
}

impl Frame {
    /// The frame about unit normal `n`.
    pub fn new(n: Vec3) -> Self {
        let (t, b) = basis(n);
        Self { t, b, n }
    }

    /// Tangent, bitangent and normal (world).
    pub fn axes(&self) -> [Vec3; 3] {
        [self.t, self.b, self.n]
    }

    /// World to local.
    #[inline]
    pub fn to_local(&self, w: Vec3) -> Vec3 {
        Vec3::new(w.dot(self.t), w.dot(self.b), w.dot(self.n))
    }

    /// Local to world.
    #[inline]
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.t * v.x + self.b * v.y + self.n * v.z
    }
}
