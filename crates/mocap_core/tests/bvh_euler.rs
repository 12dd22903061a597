//! The Euler convention against an independent hand computation: the elementary
//! rotation matrices written out entry by entry and multiplied by hand in listed order,
//! `R = R(first) · R(second) · R(third)`, acting on column vectors. This is how Blender's
//! and three.js' BVH importers compose channels.

use glam::{DMat3, DVec3};
use mocap_core::bvh::{Bvh, EulerOrder};

type M = [[f64; 3]; 3];

/// Right-handed rotation about X by `deg`, rows of the matrix.
fn rx(deg: f64) -> M {
    let (s, c) = deg.to_radians().sin_cos();
    [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
}

fn ry(deg: f64) -> M {
    let (s, c) = deg.to_radians().sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}

fn rz(deg: f64) -> M {
    let (s, c) = deg.to_radians().sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}

fn mul(a: M, b: M) -> M {
    let mut out = [[0.0; 3]; 3];
    for (r, row) in out.iter_mut().enumerate() {
        for (c, cell) in row.iter_mut().enumerate() {
            *cell = (0..3).map(|k| a[r][k] * b[k][c]).sum();
        }
    }
    out
}

fn apply(m: M, v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|r| (0..3).map(|k| m[r][k] * v[k]).sum())
}

fn assert_matrix_eq(ours: DMat3, hand: M, what: &str) {
    for (r, row) in hand.iter().enumerate() {
        for (c, want) in row.iter().enumerate() {
            let got = ours.col(c)[r];
            assert!(
                (got - want).abs() < 1e-12,
                "{what}: R[{r}][{c}] = {got}, hand {want}"
            );
        }
    }
}

#[test]
fn zxy_matches_explicit_matrices() {
    // z = 30°, x = 45°, y = 60°, listed Zrotation Xrotation Yrotation.
    let (z, x, y) = (30.0, 45.0, 60.0);
    let hand = mul(mul(rz(z), rx(x)), ry(y));
    let ours = DMat3::from_quat(EulerOrder::ZXY.to_quat([z, x, y]));
    assert_matrix_eq(ours, hand, "ZXY");

    // One entry worked out on paper: R[2][1] of Rz·Rx·Ry is sin(x) (the Y column's Z
    // component), independent of z and y.
    assert!((ours.col(1)[2] - 45f64.to_radians().sin()).abs() < 1e-12);
    // And applied to a vector: the joint's +Y axis in the parent frame.
    let v = apply(hand, [0.0, 1.0, 0.0]);
    let (sz, cz) = 30f64.to_radians().sin_cos();
    let (sx, cx) = 45f64.to_radians().sin_cos();
    let expect = [-sz * cx, cz * cx, sx];
    for k in 0..3 {
        assert!((v[k] - expect[k]).abs() < 1e-12);
    }
}

#[test]
fn every_order_composes_in_listed_order() {
    let elementary = |axis: char, deg: f64| match axis {
        'X' => rx(deg),
        'Y' => ry(deg),
        _ => rz(deg),
    };
    for order in EulerOrder::ALL {
        for angles in [
            [10.0, -20.0, 30.0],
            [170.0, 80.0, -95.0],
            [-45.0, 89.9, 120.0],
        ] {
            let axes: Vec<char> = order.name().chars().collect();
            let hand = mul(
                mul(
                    elementary(axes[0], angles[0]),
                    elementary(axes[1], angles[1]),
                ),
                elementary(axes[2], angles[2]),
            );
            assert_matrix_eq(DMat3::from_quat(order.to_quat(angles)), hand, order.name());
        }
    }
}

#[test]
fn a_parsed_joint_uses_the_same_convention() {
    // One joint with channels in file order Yrotation Zrotation Xrotation.
    let text = "HIERARCHY\nROOT A\n{\nOFFSET 0 0 0\nCHANNELS 3 Yrotation Zrotation Xrotation\nEnd Site\n{\nOFFSET 1 0 0\n}\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n20 -35 50\n";
    let b = Bvh::parse(text).unwrap();
    let hand = mul(mul(ry(20.0), rz(-35.0)), rx(50.0));
    assert_matrix_eq(DMat3::from_quat(b.local_rotation(0, 0)), hand, "parsed YZX");
    // The bone's +X (its End Site direction) in the world.
    let tip = b.local_rotation(0, 0) * DVec3::X;
    let want = apply(hand, [1.0, 0.0, 0.0]);
    assert!(tip.abs_diff_eq(DVec3::from_array(want), 1e-12));
}
