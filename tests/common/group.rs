//! A test-side adapter trait: both SO(3) and SE(3) seen through dynamic vectors and matrices,
//! so every identity is written once.

use hd2::lie::{Se3, So3, Twist, skew};
use nalgebra::{DMatrix, DVector, Matrix3, Matrix4, Vector3, Vector6};

/// What the identity suite needs of a matrix Lie group.
pub trait Group: Sized + Copy + std::fmt::Debug {
    /// Human-readable name for failure messages.
    const NAME: &'static str;
    /// Tangent dimension.
    const DIM: usize;
    /// Matrix size of the group representation.
    const N: usize;
    /// Index range of the rotation-vector part of the tangent.
    const ROT: std::ops::Range<usize>;
    fn exp(x: &DVector<f64>) -> Self;
    fn log(&self) -> DVector<f64>;
    fn matrix(&self) -> DMatrix<f64>;
    fn from_matrix(m: &DMatrix<f64>) -> Self;
    fn hat(x: &DVector<f64>) -> DMatrix<f64>;
    fn vee(m: &DMatrix<f64>) -> DVector<f64>;
    fn compose(&self, other: &Self) -> Self;
    fn inverse(&self) -> Self;
    fn adjoint(&self) -> DMatrix<f64>;
    fn ad(x: &DVector<f64>) -> DMatrix<f64>;
    fn left_jacobian(x: &DVector<f64>) -> DMatrix<f64>;
    fn right_jacobian(x: &DVector<f64>) -> DMatrix<f64>;
    fn left_jacobian_inverse(x: &DVector<f64>) -> DMatrix<f64>;
    fn right_jacobian_inverse(x: &DVector<f64>) -> DMatrix<f64>;
}

fn v3(x: &DVector<f64>) -> Vector3<f64> {
    Vector3::new(x[0], x[1], x[2])
}
fn twist(x: &DVector<f64>) -> Twist {
    Twist::from_vector(&Vector6::from_column_slice(x.as_slice()))
}
fn dm<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_column_slice(R, C, m.as_slice())
}

impl Group for So3 {
    const NAME: &'static str = "SO(3)";
    const DIM: usize = 3;
    const N: usize = 3;
    const ROT: std::ops::Range<usize> = 0..3;
    fn exp(x: &DVector<f64>) -> Self {
        So3::exp(&v3(x))
    }
    fn log(&self) -> DVector<f64> {
        DVector::from_column_slice(So3::log(self).as_slice())
    }
    fn matrix(&self) -> DMatrix<f64> {
        dm(So3::matrix(self))
    }
    fn from_matrix(m: &DMatrix<f64>) -> Self {
        So3::from_matrix(Matrix3::from_column_slice(m.as_slice())).expect("valid rotation")
    }
    fn hat(x: &DVector<f64>) -> DMatrix<f64> {
        dm(&skew(&v3(x)))
    }
    fn vee(m: &DMatrix<f64>) -> DVector<f64> {
        let w =
            hd2::lie::try_unskew(&Matrix3::from_column_slice(m.as_slice()), 1e-9).expect("so(3)");
        DVector::from_column_slice(w.as_slice())
    }
    fn compose(&self, other: &Self) -> Self {
        *self * *other
    }
    fn inverse(&self) -> Self {
        So3::inverse(self)
    }
    fn adjoint(&self) -> DMatrix<f64> {
        dm(&So3::adjoint(self))
    }
    fn ad(x: &DVector<f64>) -> DMatrix<f64> {
        dm(&skew(&v3(x)))
    }
    fn left_jacobian(x: &DVector<f64>) -> DMatrix<f64> {
        dm(&So3::left_jacobian(&v3(x)))
    }
    fn right_jacobian(x: &DVector<f64>) -> DMatrix<f64> {
        dm(&So3::right_jacobian(&v3(x)))
    }
    fn left_jacobian_inverse(x: &DVector<f64>) -> DMatrix<f64> {
        dm(&So3::left_jacobian_inverse(&v3(x)))
    }
    fn right_jacobian_inverse(x: &DVector<f64>) -> DMatrix<f64> {
        dm(&So3::right_jacobian_inverse(&v3(x)))
    }
}

impl Group for Se3 {
    const NAME: &'static str = "SE(3)";
    const DIM: usize = 6;
    const N: usize = 4;
    const ROT: std::ops::Range<usize> = 0..3;
    fn exp(x: &DVector<f64>) -> Self {
        Se3::exp(&twist(x))
    }
    fn log(&self) -> DVector<f64> {
        DVector::from_column_slice(Se3::log(self).to_vector().as_slice())
    }
    fn matrix(&self) -> DMatrix<f64> {
        dm(&self.to_matrix())
    }
    fn from_matrix(m: &DMatrix<f64>) -> Self {
        Se3::from_matrix(&Matrix4::from_column_slice(m.as_slice())).expect("valid transform")
    }
    fn hat(x: &DVector<f64>) -> DMatrix<f64> {
        dm(&twist(x).hat())
    }
    fn vee(m: &DMatrix<f64>) -> DVector<f64> {
        let t = Twist::vee(&Matrix4::from_column_slice(m.as_slice())).expect("se(3)");
        DVector::from_column_slice(t.to_vector().as_slice())
    }
    fn compose(&self, other: &Self) -> Self {
        *self * *other
    }
    fn inverse(&self) -> Self {
        Se3::inverse(self)
    }
    fn adjoint(&self) -> DMatrix<f64> {
        dm(&Se3::adjoint(self))
    }
    fn ad(x: &DVector<f64>) -> DMatrix<f64> {
        dm(&twist(x).ad())
    }
    fn left_jacobian(x: &DVector<f64>) -> DMatrix<f64> {
        dm(&Se3::left_jacobian(&twist(x)))
    }
    fn right_jacobian(x: &DVector<f64>) -> DMatrix<f64> {
        dm(&Se3::right_jacobian(&twist(x)))
    }
    fn left_jacobian_inverse(x: &DVector<f64>) -> DMatrix<f64> {
        dm(&Se3::left_jacobian_inverse(&twist(x)))
    }
    fn right_jacobian_inverse(x: &DVector<f64>) -> DMatrix<f64> {
        dm(&Se3::right_jacobian_inverse(&twist(x)))
    }
}
