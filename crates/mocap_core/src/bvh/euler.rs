//! BVH Euler angles, read exactly as Blender and three.js read them.
//!
//! A joint's rotation channels are *intrinsic* rotations applied in the order listed: for
//! `CHANNELS 3 Zrotation Xrotation Yrotation` with values `z x y` (degrees),
//!
//! ```text
//! R = Rz(z) · Rx(x) · Ry(y)        v_parent = R · v_joint   (column vectors)
//! ```
//!
//! where `Ra(θ)` is the right-handed rotation by θ about axis `a`. As a quaternion,
//! `q = qz * qx * qy` (glam multiplies like matrices). [`EulerOrder::to_quat`] composes,
//! [`EulerOrder::angles`] and [`EulerOrder::angles_near`] decompose. Angles are degrees
//! here, since that is what the file holds; everything is f64 so a read → write → read
//! cycle loses nothing visible at six decimals.

use core::fmt;
use core::str::FromStr;

use glam::{DMat3, DQuat, DVec3};

/// A coordinate axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Axis {
    /// The X axis.
    X,
    /// The Y axis.
    Y,
    /// The Z axis.
    Z,
}

impl Axis {
    /// 0, 1, 2 for X, Y, Z.
    pub fn index(self) -> usize {
        self as usize
    }

    /// The unit vector along the axis.
    pub fn unit(self) -> DVec3 {
        [DVec3::X, DVec3::Y, DVec3::Z][self.index()]
    }

    /// Rotation by `degrees` about this axis (right-handed).
    pub fn rotation(self, degrees: f64) -> DQuat {
        DQuat::from_axis_angle(self.unit(), degrees.to_radians())
    }

    fn from_index(i: usize) -> Axis {
        [Axis::X, Axis::Y, Axis::Z][i % 3]
    }
}

/// The order of three rotation channels, named as they are listed: `ZXY` means
/// `Zrotation Xrotation Yrotation`, `R = Rz · Rx · Ry`.
#[allow(clippy::upper_case_acronyms)] // axis sequences, not acronyms
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum EulerOrder {
    /// `Xrotation Yrotation Zrotation`.
    XYZ,
    /// `Xrotation Zrotation Yrotation`.
    XZY,
    /// `Yrotation Xrotation Zrotation`.
    YXZ,
    /// `Yrotation Zrotation Xrotation`.
    YZX,
    /// `Zrotation Xrotation Yrotation` (common in BVH exporters).
    ZXY,
    /// `Zrotation Yrotation Xrotation` (the CMU conversions).
    ZYX,
}

/// Below this |cos(middle angle)| the first and last axes are treated as aligned
/// (gimbal lock).
const GIMBAL_EPS: f64 = 1e-9;

impl EulerOrder {
    /// All six orders.
    pub const ALL: [EulerOrder; 6] = [
        EulerOrder::XYZ,
        EulerOrder::XZY,
        EulerOrder::YXZ,
        EulerOrder::YZX,
        EulerOrder::ZXY,
        EulerOrder::ZYX,
    ];

    /// The axes in listed order.
    pub fn axes(self) -> [Axis; 3] {
        use Axis::*;
        match self {
            EulerOrder::XYZ => [X, Y, Z],
            EulerOrder::XZY => [X, Z, Y],
            EulerOrder::YXZ => [Y, X, Z],
            EulerOrder::YZX => [Y, Z, X],
            EulerOrder::ZXY => [Z, X, Y],
            EulerOrder::ZYX => [Z, Y, X],
        }
    }

    /// The order listing these three (distinct) axes.
    pub fn from_axes(axes: [Axis; 3]) -> Option<EulerOrder> {
        Self::ALL.into_iter().find(|o| o.axes() == axes)
    }

    /// `"ZXY"` etc.
    pub fn name(self) -> &'static str {
        match self {
            EulerOrder::XYZ => "XYZ",
            EulerOrder::XZY => "XZY",
            EulerOrder::YXZ => "YXZ",
            EulerOrder::YZX => "YZX",
            EulerOrder::ZXY => "ZXY",
            EulerOrder::ZYX => "ZYX",
        }
    }

    /// `R = R(first) · R(second) · R(third)` for angles in degrees, in listed order.
    pub fn to_quat(self, degrees: [f64; 3]) -> DQuat {
        let [a, b, c] = self.axes();
        a.rotation(degrees[0]) * b.rotation(degrees[1]) * c.rotation(degrees[2])
    }

    /// Angles (degrees, listed order) of a rotation: the middle one in [−90, 90], the
    /// others in (−180, 180]. In gimbal lock (middle ±90°) the last angle is 0.
    pub fn angles(self, q: DQuat) -> [f64; 3] {
        let rad = self.decompose(q, 0.0);
        rad.map(|r| wrap_degrees(r.to_degrees()))
    }

    /// Angles of a rotation chosen to be closest to `reference` (e.g. the previous
    /// frame's), so curves stay continuous: of the two Euler solutions, each shifted by
    /// whole turns, the one nearest `reference` is returned. In gimbal lock the last
    /// angle keeps its reference value.
    pub fn angles_near(self, q: DQuat, reference: [f64; 3]) -> [f64; 3] {
        let [a, b, c] = self
            .decompose(q, reference[2].to_radians())
            .map(f64::to_degrees);
        let candidates = [[a, b, c], [a + 180.0, 180.0 - b, c + 180.0]];
        let mut best = [0.0; 3];
        let mut best_distance = f64::INFINITY;
        for cand in candidates {
            let shifted: [f64; 3] = core::array::from_fn(|i| nearest_turn(cand[i], reference[i]));
            let distance: f64 = (0..3).map(|i| (shifted[i] - reference[i]).abs()).sum();
            if distance < best_distance {
                best_distance = distance;
                best = shifted;
            }
        }
        best
    }

    /// Radians `[first, second, third]`; `lock_last` is used for the third angle in
    /// gimbal lock.
    fn decompose(self, q: DQuat, lock_last: f64) -> [f64; 3] {
        let [ai, aj, ak] = self.axes();
        let (i, j, k) = (ai.index(), aj.index(), ak.index());
        // +1 when (i, j, k) is a cyclic permutation of (x, y, z).
        let s = if j == (i + 1) % 3 { 1.0 } else { -1.0 };
        let m = DMat3::from_quat(q.normalize());
        let r = |row: usize, col: usize| m.col(col)[row];
        // R[i][k] = s·sin β;  R[i][i] = cos β cos γ;  R[i][j] = −s·cos β sin γ.
        let cos_b = r(i, i).hypot(r(i, j));
        let beta = (s * r(i, k)).atan2(cos_b);
        if cos_b > GIMBAL_EPS {
            let alpha = (-s * r(j, k)).atan2(r(k, k));
            let gamma = (-s * r(i, j)).atan2(r(i, i));
            [alpha, beta, gamma]
        } else {
            // Only α ± γ is defined: fix γ, then R · R(third, γ)⁻¹ = Ri(α) · Rj(β), whose
            // j-th column is Ri(α)·e_j = cos α e_j + s sin α e_k.
            let gamma = lock_last;
            let rest = m * DMat3::from_axis_angle(Axis::from_index(k).unit(), -gamma);
            let alpha = (s * rest.col(j)[k]).atan2(rest.col(j)[j]);
            [alpha, beta, gamma]
        }
    }
}

/// `deg + 360·n` closest to `reference`.
fn nearest_turn(deg: f64, reference: f64) -> f64 {
    deg + 360.0 * ((reference - deg) / 360.0).round()
}

/// Into (−180, 180].
fn wrap_degrees(deg: f64) -> f64 {
    let w = deg - 360.0 * (deg / 360.0).round();
    if w <= -180.0 { w + 360.0 } else { w }
}

impl fmt::Display for EulerOrder {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Error of [`EulerOrder::from_str`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{0}` is not a rotation order (expected one of XYZ, XZY, YXZ, YZX, ZXY, ZYX)")]
pub struct UnknownOrder(pub String);

impl FromStr for EulerOrder {
    type Err = UnknownOrder;

    /// Case-insensitive `"zxy"` etc.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|o| o.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| UnknownOrder(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn angle_deg(a: DQuat, b: DQuat) -> f64 {
        let d = a.inverse() * b;
        2.0 * DVec3::new(d.x, d.y, d.z)
            .length()
            .atan2(d.w.abs())
            .to_degrees()
    }

    #[test]
    fn decomposition_inverts_composition_for_every_order() {
        let samples = [
            [10.0, 20.0, 30.0],
            [-170.0, 85.0, 95.0],
            [179.0, -89.5, -1.0],
            [0.0, 0.0, 0.0],
            [45.0, 90.0, 0.0],
            [-30.0, -90.0, 60.0],
            [120.0, 150.0, -200.0],
        ];
        for order in EulerOrder::ALL {
            for deg in samples {
                let q = order.to_quat(deg);
                let back = order.angles(q);
                assert!(back[1].abs() <= 90.0 + 1e-9);
                assert!(
                    angle_deg(q, order.to_quat(back)) < 1e-9,
                    "{order} {deg:?} -> {back:?}"
                );
                let near = order.angles_near(q, deg);
                assert!(
                    angle_deg(q, order.to_quat(near)) < 1e-9,
                    "{order} {deg:?} -> {near:?}"
                );
            }
        }
    }

    #[test]
    fn near_keeps_the_reference_branch() {
        for order in EulerOrder::ALL {
            // Out-of-range angles come back verbatim when they are the reference.
            for deg in [
                [200.0, 100.0, -190.0],
                [370.0, 10.0, 5.0],
                [-720.5, 40.0, 3.0],
            ] {
                let got = order.angles_near(order.to_quat(deg), deg);
                for i in 0..3 {
                    assert!((got[i] - deg[i]).abs() < 1e-9, "{order} {deg:?} -> {got:?}");
                }
            }
            // In gimbal lock the last angle keeps its reference value.
            let deg = [25.0, 90.0, 40.0];
            let got = order.angles_near(order.to_quat(deg), deg);
            assert!(
                (got[0] - 25.0).abs() < 1e-6 && (got[2] - 40.0).abs() < 1e-6,
                "{got:?}"
            );
        }
    }

    #[test]
    fn listed_order_is_intrinsic() {
        // ZXY with z = 90°, x = 90°: first turn about Z, then about the *new* X (old Y).
        let q = EulerOrder::ZXY.to_quat([90.0, 90.0, 0.0]);
        // The joint's Z axis: X turns it from +Z to −Y (joint frame), Z then maps −Y to +X.
        assert!((q * DVec3::Z).abs_diff_eq(DVec3::X, 1e-12));
    }

    #[test]
    fn orders_parse_and_print() {
        for o in EulerOrder::ALL {
            assert_eq!(o.name().to_lowercase().parse::<EulerOrder>(), Ok(o));
            assert_eq!(EulerOrder::from_axes(o.axes()), Some(o));
        }
        assert!("XXY".parse::<EulerOrder>().is_err());
        assert_eq!(wrap_degrees(180.0), 180.0);
        assert_eq!(wrap_degrees(-180.0), 180.0);
        assert_eq!(wrap_degrees(190.0), -170.0);
    }
}
