//! A hinge joint's flexion axis, learned from how the joint bends.

use glam::Vec3;

/// A hinge's flexion axis, learned from the scatter of the child's direction in the
/// parent's frame, projected on the plane perpendicular to the child's rest direction.
#[derive(Clone, Copy, Debug)]
pub(super) struct HingeAxis {
    /// Child rest direction (unit, child frame = parent frame at rest).
    pub(super) rest: Vec3,
    /// Two unit vectors spanning the plane perpendicular to `rest`.
    pub(super) u: Vec3,
    pub(super) v: Vec3,
    /// Weighted second moments of the child direction's (u, v) components.
    pub(super) suu: f32,
    pub(super) suv: f32,
    pub(super) svv: f32,
    /// The axis before anything is learned (parent frame).
    pub(super) default: Vec3,
}

impl HingeAxis {
    pub(super) fn new(rest: Vec3, default: Vec3) -> Self {
        let rest = rest.normalize_or(Vec3::NEG_Y);
        let u = (default - rest * default.dot(rest)).normalize_or(rest.any_orthonormal_vector());
        let v = rest.cross(u);
        HingeAxis {
            rest,
            u,
            v,
            suu: 0.0,
            suv: 0.0,
            svv: 0.0,
            default: u,
        }
    }

    pub(super) fn learn(&mut self, d_parent: Vec3, weight: f32) {
        let (a, b) = (d_parent.dot(self.u), d_parent.dot(self.v));
        // Weight by how far the joint bends: a straight joint says nothing.
        let w = weight * (a * a + b * b);
        self.suu += w * a * a;
        self.suv += w * a * b;
        self.svv += w * b * b;
    }

    pub(super) fn forget(&mut self, keep: f32) {
        self.suu *= keep;
        self.suv *= keep;
        self.svv *= keep;
    }

    /// The axis (parent frame) and how sure it is (0..1).
    pub(super) fn axis(&self) -> (Vec3, f32) {
        let total = self.suu + self.svv;
        if total <= 1e-6 {
            return (self.default, 0.0);
        }
        // The bending direction is the scatter's major axis; the flexion axis is
        // perpendicular to it and to the rest direction.
        let angle = 0.5 * (2.0 * self.suv).atan2(self.suu - self.svv);
        let major = self.u * angle.cos() + self.v * angle.sin();
        let axis = self.rest.cross(major).normalize_or(self.default);
        // Eigenvalues of the 2×2 scatter: planarity = 1 − minor / major.
        let mean = 0.5 * total;
        let spread = (0.25 * (self.suu - self.svv).powi(2) + self.suv * self.suv).sqrt();
        let (hi, lo) = (mean + spread, (mean - spread).max(0.0));
        let planar = if hi > 0.0 { 1.0 - lo / hi } else { 0.0 };
        // Enough bending seen: ~ a few seconds of a 45° bend.
        let amount = total / (total + 0.5);
        (axis, planar * amount)
    }
}
