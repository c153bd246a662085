//! Small fixed-size products written out. nalgebra's generic products go through a
//! general gemm path for non-primitive scalars (dual numbers), which dominated the
//! right-hand side's time; these are the same maths, inlined.

use crate::Scalar;
use nalgebra::{Matrix3, Vector3};

/// a * b.
#[inline(always)]
pub fn mm3<T: Scalar>(a: &Matrix3<T>, b: &Matrix3<T>) -> Matrix3<T> {
    Matrix3::from_fn(|i, j| a[(i, 0)] * b[(0, j)] + a[(i, 1)] * b[(1, j)] + a[(i, 2)] * b[(2, j)])
}

/// a * v.
#[inline(always)]
pub fn mv3<T: Scalar>(a: &Matrix3<T>, v: &Vector3<T>) -> Vector3<T> {
    Vector3::new(
        a[(0, 0)] * v.x + a[(0, 1)] * v.y + a[(0, 2)] * v.z,
        a[(1, 0)] * v.x + a[(1, 1)] * v.y + a[(1, 2)] * v.z,
        a[(2, 0)] * v.x + a[(2, 1)] * v.y + a[(2, 2)] * v.z,
    )
}

/// a' * v.
#[inline(always)]
pub fn mtv3<T: Scalar>(a: &Matrix3<T>, v: &Vector3<T>) -> Vector3<T> {
    Vector3::new(
        a[(0, 0)] * v.x + a[(1, 0)] * v.y + a[(2, 0)] * v.z,
        a[(0, 1)] * v.x + a[(1, 1)] * v.y + a[(2, 1)] * v.z,
        a[(0, 2)] * v.x + a[(1, 2)] * v.y + a[(2, 2)] * v.z,
    )
}

/// a x b.
#[inline(always)]
pub fn cross<T: Scalar>(a: &Vector3<T>, b: &Vector3<T>) -> Vector3<T> {
    Vector3::new(
        a.y * b.z - a.z * b.y,
        a.z * b.x - a.x * b.z,
        a.x * b.y - a.y * b.x,
    )
}

/// a . b.
#[inline(always)]
pub fn dot<T: Scalar>(a: &Vector3<T>, b: &Vector3<T>) -> T {
    a.x * b.x + a.y * b.y + a.z * b.z
}

/// sum_k cols[k] * w[k] for five column vectors.
#[inline(always)]
pub fn combine5<T: Scalar>(cols: &[Vector3<T>; 5], w: &[T; 5]) -> Vector3<T> {
    let mut s = Vector3::new(T::zero(), T::zero(), T::zero());
    for k in 0..5 {
        s.x += cols[k].x * w[k];
        s.y += cols[k].y * w[k];
        s.z += cols[k].z * w[k];
    }
    s
}
