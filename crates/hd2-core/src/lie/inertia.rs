//! Rigid-body inertia: mass, centre of mass and rotational inertia, and the 6×6 spatial
//! inertia they make in the twist order `[ω; v]` (see the [conventions](super#conventions)).

use nalgebra::{Matrix3, Matrix6, SymmetricEigen, Vector3};

use super::so3::skew;
use super::{Se3, Twist, Wrench};
use crate::error::{Error, Result};

/// The inertia of a rigid body in some frame `{B}` (a link's joint frame, as URDF's
/// `<inertial>` after its origin is applied): mass `m`, centre of mass `c` and the rotational
/// inertia `Ī` **about the centre of mass**, both in `{B}`'s coordinates (Pinocchio's
/// `Inertia(mass, lever, inertia)`).
///
/// Its spatial inertia at `{B}`'s origin, on twists `[ω; v]` and giving momenta `[h; p]`
/// (angular momentum about the origin, linear momentum), is
///
/// ```text
/// I = [ Ī + m [c]×[c]×ᵀ   m [c]× ]
///     [ m [c]×ᵀ           m 1    ]
/// ```
///
/// Identities: `½ tᵀ I t` is the kinetic energy of the body moving with twist `t`; `I` is
/// symmetric positive semi-definite; `Ad*(T) I Ad(T)⁻¹` is the inertia expressed in `T`'s target
/// frame ([`Inertia::transformed`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia {
    mass: f64,
    com: Vector3<f64>,
    rotational: Matrix3<f64>,
}

impl Default for Inertia {
    fn default() -> Self {
        Self::zero()
    }
}

impl Inertia {
    /// A massless body (the default of a link with no inertial data).
    #[must_use]
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            com: Vector3::zeros(),
            rotational: Matrix3::zeros(),
        }
    }

    /// Validates and builds an inertia. `rotational` is about the centre of mass `com` (kg·m²).
    ///
    /// Errors ([`Error::InvalidModel`], naming `what`): a mass that is negative or not finite,
    /// a non-finite centre or inertia, an inertia that is not symmetric (to 1e-9 of its
    /// largest entry), one with a negative principal moment, or principal moments that break
    /// the triangle inequality `I₁ + I₂ ≥ I₃` (no rigid body has them; MuJoCo refuses them
    /// too). Both tests allow 1e-9 of the trace, so values printed to nine digits pass.
    pub fn new(mass: f64, com: Vector3<f64>, rotational: Matrix3<f64>, what: &str) -> Result<Self> {
        let bad = |why: String| Error::InvalidModel {
            reason: format!("{what}: {why}"),
        };
        if !(mass.is_finite() && mass >= 0.0) {
            return Err(bad(format!(
                "mass {} is not a finite number ≥ 0 (kg)",
                crate::Num(mass)
            )));
        }
        if !com.iter().chain(rotational.iter()).all(|x| x.is_finite()) {
            return Err(bad(
                "the centre of mass or the inertia has a non-finite entry".into(),
            ));
        }
        let scale = rotational.amax();
        let asym = (rotational - rotational.transpose()).amax();
        if asym > 1e-9 * scale {
            return Err(bad(format!(
                "the inertia is not symmetric (max |I − Iᵀ| = {})",
                crate::Num(asym)
            )));
        }
        let rotational = (rotational + rotational.transpose()) * 0.5;
        let mut moments = SymmetricEigen::new(rotational).eigenvalues;
        moments
            .as_mut_slice()
            .sort_by(|a, b| a.partial_cmp(b).unwrap_or(core::cmp::Ordering::Equal));
        let tol = 1e-9 * rotational.trace().abs().max(f64::MIN_POSITIVE);
        if moments[0] < -tol {
            return Err(bad(format!(
                "the inertia has a negative principal moment ({} kg·m²)",
                crate::Num(moments[0])
            )));
        }
        if moments[0] + moments[1] < moments[2] - tol {
            return Err(bad(format!(
                "the principal moments {}, {}, {} kg·m² break the triangle inequality I₁ + I₂ ≥ I₃ (no rigid body has them)",
                crate::Num(moments[0]),
                crate::Num(moments[1]),
                crate::Num(moments[2])
            )));
        }
        Ok(Self {
            mass,
            com,
            rotational,
        })
    }

    /// From URDF's six entries `ixx ixy ixz iyy iyz izz` of the inertia about the centre of
    /// mass in the frame `frame` (URDF's `<inertial><origin>`, relative to the link frame):
    /// the body's inertia in the link frame, `c = p`, `Ī = R I Rᵀ`, validated as
    /// [`Inertia::new`] does.
    pub fn from_urdf(mass: f64, frame: &Se3, six: [f64; 6], what: &str) -> Result<Self> {
        let [xx, xy, xz, yy, yz, zz] = six;
        let local = Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz);
        let inertial = Self::new(mass, Vector3::zeros(), local, what)?;
        Ok(inertial.transformed(frame))
    }

    /// [`Inertia::from_urdf`] for files written by others: only a non-finite entry or a negative
    /// mass is an error; principal moments that are negative or break the triangle inequality
    /// are kept as written, as urdfdom and Pinocchio keep them (CAD exports often have them:
    /// 1 of the 69 files of the URDF corpus the tests read), so such a file still loads for its
    /// kinematics and gives the dynamics its author wrote. [`Inertia::is_physical`] tells them
    /// apart.
    pub fn from_urdf_as_written(mass: f64, frame: &Se3, six: [f64; 6], what: &str) -> Result<Self> {
        if !(mass.is_finite() && mass >= 0.0 && six.iter().all(|x| x.is_finite())) {
            return Self::from_urdf(mass, frame, six, what);
        }
        let [xx, xy, xz, yy, yz, zz] = six;
        let local = Self {
            mass,
            com: Vector3::zeros(),
            rotational: Matrix3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz),
        };
        Ok(local.transformed(frame))
    }

    /// `true` when [`Inertia::new`] would accept this body: its principal moments are
    /// non-negative and satisfy the triangle inequality (to 1e-9 of the trace).
    #[must_use]
    pub fn is_physical(&self) -> bool {
        Self::new(self.mass, self.com, self.rotational, "").is_ok()
    }

    /// The mass (kg).
    #[must_use]
    pub fn mass(&self) -> f64 {
        self.mass
    }

    /// The centre of mass in the body frame (m).
    #[must_use]
    pub fn com(&self) -> &Vector3<f64> {
        &self.com
    }

    /// The rotational inertia about the centre of mass, in the body frame's axes (kg·m²).
    #[must_use]
    pub fn rotational(&self) -> &Matrix3<f64> {
        &self.rotational
    }

    /// The rotational inertia's six distinct entries in URDF's order `[ixx, ixy, ixz, iyy, iyz,
    /// izz]` (what [`Inertia::from_urdf`] takes, and what the URDF, MJCF and device-file writers
    /// print).
    #[must_use]
    pub fn urdf_entries(&self) -> [f64; 6] {
        let r = &self.rotational;
        [
            r[(0, 0)],
            r[(0, 1)],
            r[(0, 2)],
            r[(1, 1)],
            r[(1, 2)],
            r[(2, 2)],
        ]
    }

    /// `true` when the body has neither mass nor rotational inertia.
    #[must_use]
    pub fn is_zero(&self) -> bool {
        self.mass == 0.0 && self.rotational.iter().all(|x| *x == 0.0)
    }

    /// The same body described in the target frame of `target_from_body`: `c' = R c + p`,
    /// `Ī' = R Ī Rᵀ`. Identity: `transformed(T).matrix() = Ad*(T) I Ad(T⁻¹)`.
    #[must_use]
    pub fn transformed(&self, target_from_body: &Se3) -> Self {
        let r = target_from_body.rotation().matrix();
        Self {
            mass: self.mass,
            com: r * self.com + target_from_body.translation(),
            rotational: symmetric(r * self.rotational * r.transpose()),
        }
    }

    /// Two bodies rigidly joined, both described in the same frame: the masses add, the centre
    /// of mass is their weighted mean, and the rotational inertias move to it by the parallel-
    /// axis theorem. Identity: `(a + b).matrix() = a.matrix() + b.matrix()`.
    #[must_use]
    pub fn combined(&self, other: &Self) -> Self {
        let mass = self.mass + other.mass;
        if mass == 0.0 {
            return Self {
                mass,
                com: Vector3::zeros(),
                rotational: self.rotational + other.rotational,
            };
        }
        let com = (self.com * self.mass + other.com * other.mass) / mass;
        // Ī about the new centre: Ī_k + m_k [d_k]×[d_k]×ᵀ, d_k = c_k − c.
        let shift = |b: &Self| {
            let d = skew(&(b.com - com));
            b.rotational + d * d.transpose() * b.mass
        };
        Self {
            mass,
            com,
            rotational: shift(self) + shift(other),
        }
    }

    /// The 6×6 spatial inertia at the body frame's origin, on twists `[ω; v]` (see the type's
    /// docs). Symmetric positive semi-definite.
    #[must_use]
    pub fn matrix(&self) -> Matrix6<f64> {
        let c = skew(&self.com);
        let mc = c * self.mass;
        let mut m = Matrix6::zeros();
        // Symmetrised: (m c)·c and c·(m c) round differently.
        let top = self.rotational + mc * c.transpose();
        m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&((top + top.transpose()) * 0.5));
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&mc);
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&mc.transpose());
        m.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(Matrix3::identity() * self.mass));
        m
    }

    /// The momentum `[h; p]` of the body moving with twist `t` (both in the body frame):
    /// `I t`. Identity: `½ t · (I t)` is the kinetic energy.
    #[must_use]
    pub fn momentum(&self, t: &Twist) -> Wrench {
        Wrench::from_vector(&(self.matrix() * t.to_vector()))
    }
}

/// `(A + Aᵀ)/2`: a product like `R Ī Rᵀ` is symmetric only to rounding.
fn symmetric(a: Matrix3<f64>) -> Matrix3<f64> {
    (a + a.transpose()) * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lie::So3;

    fn body() -> Inertia {
        Inertia::new(
            1.3,
            Vector3::new(0.1, -0.2, 0.05),
            Matrix3::new(
                0.02, 0.001, -0.002, 0.001, 0.03, 0.0005, -0.002, 0.0005, 0.025,
            ),
            "test body",
        )
        .unwrap()
    }

    #[test]
    fn kinetic_energy_is_the_sum_over_point_masses() {
        // A body of four point masses: the spatial inertia's energy ½ tᵀ I t equals
        // Σ ½ m_k |v + ω × x_k|², and its mass, centre and inertia are the textbook sums.
        let pts = [
            (0.3, Vector3::new(0.1, 0.0, 0.2)),
            (0.5, Vector3::new(-0.2, 0.1, 0.0)),
            (0.2, Vector3::new(0.0, -0.3, 0.1)),
            (0.4, Vector3::new(0.05, 0.05, -0.25)),
        ];
        let total = pts
            .iter()
            .map(|(m, x)| Inertia {
                mass: *m,
                com: *x,
                rotational: Matrix3::zeros(),
            })
            .fold(Inertia::zero(), |a, b| a.combined(&b));
        let t = Twist::new(Vector3::new(0.3, -1.1, 0.7), Vector3::new(0.2, 0.5, -0.4));
        let energy: f64 = pts
            .iter()
            .map(|(m, x)| 0.5 * m * (t.linear + t.angular.cross(x)).norm_squared())
            .sum();
        let e = 0.5 * t.to_vector().dot(&(total.matrix() * t.to_vector()));
        assert!((e - energy).abs() < 1e-15, "{e} vs {energy}");
        assert!((total.mass() - 1.4).abs() < 1e-15);
    }

    #[test]
    fn transformed_is_the_coadjoint_congruence() {
        let b = body();
        let t = Se3::new(So3::from_rpy(0.3, -0.7, 1.2), Vector3::new(0.4, -0.1, 0.9));
        let lhs = b.transformed(&t).matrix();
        let rhs = t.coadjoint() * b.matrix() * t.inverse().adjoint();
        assert!((lhs - rhs).amax() < 1e-15, "{}", (lhs - rhs).amax());
        // Combining is adding the spatial matrices.
        let other = body().transformed(&t);
        let sum = b.combined(&other).matrix() - b.matrix() - other.matrix();
        assert!(sum.amax() < 1e-15);
    }

    #[test]
    fn unphysical_inertias_are_refused() {
        let z = Vector3::zeros();
        for (m, i, needle) in [
            (-1.0, Matrix3::identity(), "mass"),
            (f64::NAN, Matrix3::identity(), "mass"),
            (
                1.0,
                Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 3.0)),
                "triangle",
            ),
            (
                1.0,
                Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, 1.0)),
                "negative",
            ),
            (
                1.0,
                Matrix3::new(1.0, 0.5, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
                "symmetric",
            ),
            (1.0, Matrix3::identity() * f64::INFINITY, "non-finite"),
        ] {
            let e = Inertia::new(m, z, i, "link 'x'").unwrap_err().to_string();
            assert!(e.contains(needle) && e.contains("link 'x'"), "{e}");
        }
        // A slender rod (I₁ ≈ 0, I₂ = I₃) is physical.
        assert!(
            Inertia::new(
                1.0,
                z,
                Matrix3::from_diagonal(&Vector3::new(0.0, 1.0, 1.0)),
                "rod"
            )
            .is_ok()
        );
    }
}
