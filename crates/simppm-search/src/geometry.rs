//! Axis-aligned boxes of points.

/// An axis-aligned box; empty when `min > max` on any axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// Smallest corner.
    pub min: [f32; 3],
    /// Largest corner.
    pub max: [f32; 3],
}

impl Aabb {
    /// The empty box.
    pub const EMPTY: Self = Self {
        min: [f32::INFINITY; 3],
        max: [f32::NEG_INFINITY; 3],
    };

    /// The smallest box holding every point.
    pub fn of_points(points: impl IntoIterator<Item = [f32; 3]>) -> Self {
        let mut b = Self::EMPTY;
        for p in points {
            b.add(p);
        }
        b
    }

    /// Grows the box to hold `p`.
    #[inline(always)]
    pub fn add(&mut self, p: [f32; 3]) {
        for k in 0..3 {
            self.min[k] = self.min[k].min(p[k]);
            self.max[k] = self.max[k].max(p[k]);
        }
    }

    /// The box grown by `r` on every side, plus a few ulps of the coordinates'
    /// magnitude so that rounding in `min - r` can never drop a point whose
    /// computed distance to a query inside the box is below `r`.
    pub fn grown_conservatively(&self, r: f32) -> Self {
        let magnitude = (0..3)
            .map(|k| self.min[k].abs().max(self.max[k].abs()))
            .fold(0.0f32, f32::max);
        let pad = r * (1.0 + 1.0 / 4096.0) + magnitude * (4.0 * f32::EPSILON);
        Self {
            min: [self.min[0] - pad, self.min[1] - pad, self.min[2] - pad],
            max: [self.max[0] + pad, self.max[1] + pad, self.max[2] + pad],
        }
    }

    /// Whether `p` lies in the closed box.
    #[inline(always)]
    pub fn contains(&self, p: [f32; 3]) -> bool {
        // Non-short-circuit `&`: branch-free, which matters in the clipping loop.
        (p[0] >= self.min[0])
            & (p[0] <= self.max[0])
            & (p[1] >= self.min[1])
            & (p[1] <= self.max[1])
            & (p[2] >= self.min[2])
            & (p[2] <= self.max[2])
    }

    /// The axis of largest extent and that extent (0 for a point, negative
    /// for the empty box).
    pub fn longest_axis(&self) -> (usize, f32) {
        let e = [
            self.max[0] - self.min[0],
            self.max[1] - self.min[1],
            self.max[2] - self.min[2],
        ];
        let axis = if e[0] >= e[1] && e[0] >= e[2] {
            0
        } else if e[1] >= e[2] {
            1
        } else {
            2
        };
        (axis, e[axis])
    }

    /// The centre of the box along `axis`.
    pub fn midpoint(&self, axis: usize) -> f32 {
        0.5 * (self.min[axis] + self.max[axis])
    }
}

/// Reorders `queries` so that those with coordinate `< plane` on `axis` come
/// first and returns how many they are; never 0 or `len` for two or more
/// queries (a plane that leaves a side empty falls back to the median).
pub(crate) fn partition(positions: &[[f32; 3]], queries: &mut [u32], axis: usize, plane: f32) -> usize {
    let coord = |q: u32| positions[q as usize][axis];
    let mut left = 0;
    for i in 0..queries.len() {
        if coord(queries[i]) < plane {
            queries.swap(i, left);
            left += 1;
        }
    }
    if left == 0 || left == queries.len() {
        let mid = queries.len() / 2;
        queries.select_nth_unstable_by(mid, |&a, &b| coord(a).total_cmp(&coord(b)).then(a.cmp(&b)));
        return mid;
    }
    left
}
