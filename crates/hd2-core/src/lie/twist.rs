//! Twists (elements of se(3), `[ω; v]`) and wrenches (elements of se*(3), `[m; f]`).
//! See the [conventions](super#conventions).

use core::ops::{Add, Mul, Neg, Sub};

use nalgebra::{Matrix3, Matrix4, Matrix6, Vector3, Vector6};

use super::so3::{check_skew, skew};
use crate::error::{Error, Result};

/// A twist `[ω; v]` (paper Eq. 2–3): angular part on top, linear part below.
///
/// As a velocity, `v` is the velocity of the body point that coincides with the origin of the
/// frame the twist is expressed in (paper Eq. 4), not of any particular body origin.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Twist {
    /// Angular part `ω`.
    pub angular: Vector3<f64>,
    /// Linear part `v`.
    pub linear: Vector3<f64>,
}

/// A wrench `[m; f]`: moment on top, force below, so that [`Wrench::power`] is a dot product.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Wrench {
    /// Moment `m` about the origin of the frame the wrench is expressed in.
    pub moment: Vector3<f64>,
    /// Force `f`.
    pub force: Vector3<f64>,
}

impl Twist {
    /// A twist from its angular and linear parts.
    #[inline]
    #[must_use]
    pub fn new(angular: Vector3<f64>, linear: Vector3<f64>) -> Self {
        Self { angular, linear }
    }

    /// The zero twist.
    #[inline]
    #[must_use]
    pub fn zero() -> Self {
        Self::default()
    }

    /// From a 6-vector `[ω; v]`.
    #[inline]
    #[must_use]
    pub fn from_vector(x: &Vector6<f64>) -> Self {
        Self {
            angular: x.fixed_rows::<3>(0).into(),
            linear: x.fixed_rows::<3>(3).into(),
        }
    }

    /// To a 6-vector `[ω; v]`.
    #[inline]
    #[must_use]
    pub fn to_vector(&self) -> Vector6<f64> {
        let (w, v) = (&self.angular, &self.linear);
        Vector6::new(w.x, w.y, w.z, v.x, v.y, v.z)
    }

    /// `true` when every component is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.angular
            .iter()
            .chain(self.linear.iter())
            .all(|x| x.is_finite())
    }

    /// The 4×4 twist matrix `ξ̂ = [[skew(ω), v], [0, 0]]` (paper Eq. 2).
    ///
    /// Identity: `vee(hat(ξ)) = ξ`.
    ///
    /// ```
    /// use hd2_core::lie::Twist;
    /// use nalgebra::Vector3;
    /// let xi = Twist::new(Vector3::new(1.0, 2.0, 3.0), Vector3::new(4.0, 5.0, 6.0));
    /// assert_eq!(Twist::vee(&xi.hat()).unwrap(), xi);
    /// ```
    #[must_use]
    pub fn hat(&self) -> Matrix4<f64> {
        let mut m = Matrix4::zeros();
        m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&skew(&self.angular));
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.linear);
        m
    }

    /// The twist of a 4×4 se(3) matrix (paper Eq. 3's unskew): checks that the matrix is
    /// finite, its 3×3 block skew-symmetric (to [`DEFAULT_TOLERANCE`](super::DEFAULT_TOLERANCE),
    /// relative) and its last row zero.
    pub fn vee(m: &Matrix4<f64>) -> Result<Self> {
        const WHAT: &str = "se(3) matrix";
        if !m.iter().all(|x| x.is_finite()) {
            return Err(Error::NotFinite { what: WHAT });
        }
        let row = [m[(3, 0)], m[(3, 1)], m[(3, 2)], m[(3, 3)]];
        if row != [0.0; 4] {
            return Err(Error::BadLastRow {
                what: WHAT,
                row,
                expected: [0.0; 4],
            });
        }
        let w: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into();
        check_skew(&w, WHAT, super::DEFAULT_TOLERANCE)?;
        Ok(Self {
            angular: super::unskew(&w),
            linear: m.fixed_view::<3, 1>(0, 3).into(),
        })
    }

    /// The 6×6 matrix `ad(ξ) = [[skew(ω), 0], [skew(v), skew(ω)]]` of the Lie bracket.
    ///
    /// Identity: `ad(ξ₁) ξ₂ = vee(ξ̂₁ ξ̂₂ − ξ̂₂ ξ̂₁)`, the derivative of `Ad(exp(t ξ₁))` at 0.
    #[must_use]
    pub fn ad(&self) -> Matrix6<f64> {
        let w = skew(&self.angular);
        let mut m = Matrix6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&w);
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&w);
        m.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&skew(&self.linear));
        m
    }

    /// The Lie bracket `[ξ₁, ξ₂] = ad(ξ₁) ξ₂ = [ω₁ × ω₂; ω₁ × v₂ + v₁ × ω₂]`.
    #[must_use]
    pub fn bracket(&self, other: &Twist) -> Twist {
        Twist {
            angular: self.angular.cross(&other.angular),
            linear: self.angular.cross(&other.linear) + self.linear.cross(&other.angular),
        }
    }
}

impl Wrench {
    /// A wrench from its moment and force.
    #[inline]
    #[must_use]
    pub fn new(moment: Vector3<f64>, force: Vector3<f64>) -> Self {
        Self { moment, force }
    }

    /// From a 6-vector `[m; f]`.
    #[inline]
    #[must_use]
    pub fn from_vector(x: &Vector6<f64>) -> Self {
        Self {
            moment: x.fixed_rows::<3>(0).into(),
            force: x.fixed_rows::<3>(3).into(),
        }
    }

    /// To a 6-vector `[m; f]`.
    #[inline]
    #[must_use]
    pub fn to_vector(&self) -> Vector6<f64> {
        let (m, f) = (&self.moment, &self.force);
        Vector6::new(m.x, m.y, m.z, f.x, f.y, f.z)
    }

    /// The power `m·ω + f·v` the wrench delivers on a twist expressed in the same frame.
    ///
    /// Identity: invariant under a change of frame,
    /// `(Ad*(T) w).power(Ad(T) t) = w.power(t)`.
    #[inline]
    #[must_use]
    pub fn power(&self, twist: &Twist) -> f64 {
        self.moment.dot(&twist.angular) + self.force.dot(&twist.linear)
    }
}

macro_rules! vector_space_ops {
    ($t:ident, $a:ident, $b:ident) => {
        impl Add for $t {
            type Output = $t;
            #[inline]
            fn add(self, rhs: $t) -> $t {
                $t {
                    $a: self.$a + rhs.$a,
                    $b: self.$b + rhs.$b,
                }
            }
        }
        impl Sub for $t {
            type Output = $t;
            #[inline]
            fn sub(self, rhs: $t) -> $t {
                $t {
                    $a: self.$a - rhs.$a,
                    $b: self.$b - rhs.$b,
                }
            }
        }
        impl Neg for $t {
            type Output = $t;
            #[inline]
            fn neg(self) -> $t {
                $t {
                    $a: -self.$a,
                    $b: -self.$b,
                }
            }
        }
        impl Mul<f64> for $t {
            type Output = $t;
            #[inline]
            fn mul(self, s: f64) -> $t {
                $t {
                    $a: self.$a * s,
                    $b: self.$b * s,
                }
            }
        }
    };
}
vector_space_ops!(Twist, angular, linear);
vector_space_ops!(Wrench, moment, force);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bracket_by_hand() {
        // [ω = x, 0] with [ω = y, 0]: [x, y] = z.
        let a = Twist::new(Vector3::x(), Vector3::zeros());
        let b = Twist::new(Vector3::y(), Vector3::zeros());
        assert_eq!(a.bracket(&b).angular, Vector3::z());
        // pure rotation about z with pure translation along x: ω × v = z × x = y.
        let r = Twist::new(Vector3::z(), Vector3::zeros());
        let t = Twist::new(Vector3::zeros(), Vector3::x());
        assert_eq!(r.bracket(&t), Twist::new(Vector3::zeros(), Vector3::y()));
        assert_eq!((r.ad() * t.to_vector()), r.bracket(&t).to_vector());
    }

    #[test]
    fn vee_rejects_non_se3() {
        let mut m = Twist::new(Vector3::x(), Vector3::y()).hat();
        m[(3, 3)] = 1.0;
        assert!(matches!(Twist::vee(&m), Err(Error::BadLastRow { .. })));
        m[(3, 3)] = 0.0;
        m[(0, 0)] = 0.5;
        assert!(matches!(
            Twist::vee(&m),
            Err(Error::NotSkewSymmetric { .. })
        ));
    }

    #[test]
    fn power_by_hand() {
        let w = Wrench::new(Vector3::new(1.0, 0.0, 0.0), Vector3::new(0.0, 2.0, 0.0));
        let t = Twist::new(Vector3::new(3.0, 0.0, 0.0), Vector3::new(0.0, 5.0, 7.0));
        assert_eq!(w.power(&t), 3.0 + 10.0);
    }
}
