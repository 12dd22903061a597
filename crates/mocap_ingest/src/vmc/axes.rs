//! Unity's VMC axes ↔ ours.
//!
//! Unity: left-handed, +Y up, +Z forward, +X right. Ours (the Bevy world, and the
//! canonical skeleton in it): right-handed, +Y up, and the actor faces +Z at calibration
//! with its left at +X. A humanoid facing +Z has its right at +X in Unity and at −X here,
//! so the frames differ by the mirror `M = diag(−1, 1, 1)` (X flipped):
//!
//! - position: `(x, y, z) ↦ (−x, y, z)`;
//! - rotation: `R ↦ M R M`. For the rotation by angle θ about unit axis `a`, `M R M` is the
//!   rotation by −θ about `M a` (a mirror flips handedness, so the sense of turning flips),
//!   i.e. by θ about `−M a = (a_x, −a_y, −a_z)`. On a quaternion `(x, y, z, w)` that is
//!   `(x, −y, −z, w)`.
//!
//! Both maps are involutions (the same function converts either way) and rotation maps
//! keep products and act consistently on vectors: `conv(q) * conv(v) = conv(q * v)`.

use mocap_core::glam::{Quat, Vec3};

/// A position in Unity's axes from ours, or ours from Unity's (X flipped).
pub fn position(v: Vec3) -> Vec3 {
    Vec3::new(-v.x, v.y, v.z)
}

/// A rotation in Unity's axes from ours, or ours from Unity's: `(x, y, z, w) ↦ (x, −y, −z, w)`.
pub fn rotation(q: Quat) -> Quat {
    Quat::from_xyzw(q.x, -q.y, -q.z, q.w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mocap_core::frames::angle_between;

    fn rotations() -> Vec<Quat> {
        let mut out = vec![Quat::IDENTITY];
        let mut s = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f32 / (1u64 << 53) as f32 * 2.0 - 1.0
        };
        for _ in 0..200 {
            let axis = Vec3::new(next(), next(), next());
            if axis.length() > 0.1 {
                out.push(Quat::from_axis_angle(axis.normalize(), next() * 3.1));
            }
        }
        out
    }

    #[test]
    fn round_trips_are_exact() {
        for q in rotations() {
            assert_eq!(rotation(rotation(q)), q);
            let v = q * Vec3::new(0.3, -1.2, 0.7);
            assert_eq!(position(position(v)), v);
        }
    }

    /// The conversion is a change of frame: rotating a vector and then converting it is
    /// converting both and rotating in the other frame; products are kept.
    #[test]
    fn rotations_act_on_converted_vectors_and_compose() {
        let all = rotations();
        for (i, &a) in all.iter().enumerate() {
            let b = all[(i * 7 + 3) % all.len()];
            let v = Vec3::new(0.2, 0.9, -0.4);
            let ours = a * v;
            let unity = rotation(a) * position(v);
            assert!(position(ours).abs_diff_eq(unity, 1e-5), "{a:?}");
            assert!(angle_between(rotation(a * b), rotation(a) * rotation(b)) < 1e-4);
        }
    }

    /// The facts the conversion is built on: our actor's left (+X) is Unity's left (−X),
    /// forward (+Z) and up (+Y) stay; a turn to the actor's left about the vertical is a
    /// turn to its left in Unity too (the mirrored angle has the opposite sign).
    #[test]
    fn body_directions_keep_their_meaning() {
        assert_eq!(position(Vec3::X), -Vec3::X);
        assert_eq!(position(Vec3::Y), Vec3::Y);
        assert_eq!(position(Vec3::Z), Vec3::Z);
        // Ours: turning left (towards +X) from facing +Z is +90° about +Y.
        let left_turn = Quat::from_rotation_y(90f32.to_radians());
        assert!((left_turn * Vec3::Z).abs_diff_eq(Vec3::X, 1e-6));
        // Unity: the same turn brings +Z to its left, −X; as a left-handed rotation that
        // is −90° about +Y written in right-handed quaternion algebra.
        let unity = rotation(left_turn);
        assert!((unity * Vec3::Z).abs_diff_eq(-Vec3::X, 1e-6));
    }
}
