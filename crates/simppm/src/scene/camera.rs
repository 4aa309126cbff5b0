//! The pinhole camera.

use glam::Vec3;

/// A pinhole camera. Row 0 of the image is the top, column 0 the left
/// (right = forward × up).
#[derive(Clone, Debug)]
pub struct Camera {
    /// Eye position.
    pub eye: Vec3,
    /// Point looked at.
    pub look_at: Vec3,
    /// Full vertical field of view in degrees.
    pub fov_y_deg: f32,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    forward: Vec3,
    right: Vec3,
    up: Vec3,
    tan_half: f32,
}

impl Camera {
    /// A camera at `eye` looking at `look_at`; `up` need not be orthogonal.
    pub fn new(eye: Vec3, look_at: Vec3, up: Vec3, fov_y_deg: f32, width: u32, height: u32) -> Self {
        let forward = (look_at - eye).normalize();
        let right = forward.cross(up).normalize();
        let up = right.cross(forward);
        Self {
            eye,
            look_at,
            fov_y_deg,
            width,
            height,
            forward,
            right,
            up,
            tan_half: (fov_y_deg.to_radians() * 0.5).tan(),
        }
    }

    /// Number of pixels.
    pub fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Unit direction through image point (`x`, `y`) in pixels from the top
    /// left corner (pixel (i, j) covers [i, i+1) × [j, j+1)).
    pub fn direction(&self, x: f32, y: f32) -> Vec3 {
        let aspect = self.width as f32 / self.height as f32;
        let sx = (2.0 * x / self.width as f32 - 1.0) * self.tan_half * aspect;
        let sy = (1.0 - 2.0 * y / self.height as f32) * self.tan_half;
        (self.forward + self.right * sx + self.up * sy).normalize()
    }

    /// Side of a pixel, in scene units, at distance `d` along the view axis.
    pub fn pixel_footprint(&self, d: f32) -> f32 {
        2.0 * d * self.tan_half / self.height as f32
    }

    /// Unit viewing direction.
    pub fn forward(&self) -> Vec3 {
        self.forward
    }

    /// Distance from the eye to the image plane on which a pixel is one
    /// unit square (`height / (2 tan(fov/2))`): a camera ray's density in
    /// solid angle is `d² / cos³θ` per pixel, θ off the view axis.
    pub fn image_plane_distance(&self) -> f32 {
        self.height as f32 / (2.0 * self.tan_half)
    }

    /// Where the point `p` appears on the image: `(x, y)` in pixels from
    /// the top left corner, as [`Camera::direction`] takes them, and the
    /// cosine between the view axis and the direction to `p`; `None` where
    /// `p` lies behind the eye or outside the image.
    pub fn project(&self, p: Vec3) -> Option<(f32, f32, f32)> {
        let d = (p - self.eye).normalize();
        let cos = d.dot(self.forward);
        if cos.is_nan() || cos <= 0.0 {
            return None;
        }
        let aspect = self.width as f32 / self.height as f32;
        let sx = d.dot(self.right) / (cos * self.tan_half * aspect);
        let sy = d.dot(self.up) / (cos * self.tan_half);
        let x = (sx + 1.0) * 0.5 * self.width as f32;
        let y = (1.0 - sy) * 0.5 * self.height as f32;
        let inside = (0.0..self.width as f32).contains(&x) && (0.0..self.height as f32).contains(&y);
        inside.then_some((x, y, cos))
    }
}
