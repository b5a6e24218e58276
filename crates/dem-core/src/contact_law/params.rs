//! The parameters of the contact law and their domains.

use serde::{Deserialize, Serialize};

use crate::error::CoreError;
use crate::math::Real;

/// How the springs of a contact stiffen with its overlap δ: the factor s
/// that multiplies both stiffnesses, f_n = k_n s δ and f_t = −k_t s ξ.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ContactLaw {
    /// s = 1: the linear spring–dashpot (Cundall–Strack) law, LAMMPS
    /// `gran/hooke/history` or `pair granular hooke … tangential
    /// linear_history`. The default.
    #[default]
    Linear,
    /// s = a = √(R* δ), the contact radius of two elastic spheres with
    /// reduced radius R* = R_i R_j/(R_i + R_j): Hertz's normal force
    /// f_n = k_n √(R* δ) δ, and Mindlin's no-slip tangential stiffness
    /// k_t a on the tangential displacement ξ, capped by Coulomb as in the
    /// linear law. With material constants, k_n = 4E*/3 and k_t = 8G*
    /// ([`ContactParams::hertz_mindlin`]). It is LAMMPS `pair granular
    /// hertz/material … tangential mindlin NULL … damping mass_velocity`.
    HertzMindlin,
}

impl ContactLaw {
    /// Whether this is the linear law (the default, left out of the JSON of
    /// a configuration, so that runs made before the Hertz–Mindlin law
    /// existed keep their identity).
    pub fn is_linear(&self) -> bool {
        *self == ContactLaw::Linear
    }
}

/// Rolling resistance: a rolling spring on the relative rotation of the
/// two disks with a Coulomb-like cap, LAMMPS `pair granular … rolling sds`
/// in 2D (without its dashpot). The spring ξ_r grows by
/// Δξ_r = R* (Δθ_i − Δθ_j) between evaluations (R* the reduced radius; a
/// rigid rotation of the pair leaves it unchanged), its force is
/// f_r = −k_r s ξ_r (k_r = (k_r/k_n) k_n, s the law's stiffness factor),
/// capped at |f_r| ≤ μ_r max(f_n, 0) with ξ_r reset to −f_r/(k_r s) where
/// the cap holds, and it adds the rolling torque M = R* f_r to disk i and
/// −M to disk j (no force).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RollingResistance {
    /// Rolling to normal stiffness ratio k_r/k_n.
    pub kr_ratio: Real,
    /// Rolling friction coefficient μ_r (the cap of |f_r| over f_n).
    pub mu_r: Real,
}

/// Parameters of the contact law. Units: r̄ = 1, k_n = 1, density 1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContactParams {
    /// How the stiffnesses depend on the overlap. Default linear.
    #[serde(skip_serializing_if = "ContactLaw::is_linear")]
    pub law: ContactLaw,
    /// Normal stiffness k_n. Default 1. With [`ContactLaw::HertzMindlin`]
    /// it is the coefficient of f_n = k_n √(R* δ) δ (a modulus, 4E*/3).
    pub kn: Real,
    /// Tangential to normal stiffness ratio k_t/k_n. Default 0.5. With
    /// [`ContactLaw::HertzMindlin`], 3(1 − ν)/(2 − ν) for one material of
    /// Poisson ratio ν (Mindlin's 8G* over Hertz's 4E*/3).
    pub kt_ratio: Real,
    /// Coulomb friction coefficient μ. Default 0.5.
    pub mu: Real,
    /// Rolling resistance, if any. Default none (left out of the JSON while
    /// none).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rolling: Option<RollingResistance>,
    /// Normal damping rate γ_n (force −γ_n m_eff v_n). Default 0.5, as in the
    /// LAMMPS reference runs; relaxers switch dashpots off themselves.
    pub gamma_n: Real,
    /// Tangential damping rate γ_t (force −γ_t m_eff v_t). Default 0.25.
    pub gamma_t: Real,
}

impl Default for ContactParams {
    fn default() -> Self {
        ContactParams {
            law: ContactLaw::Linear,
            kn: 1.0,
            kt_ratio: 0.5,
            mu: 0.5,
            rolling: None,
            gamma_n: 0.5,
            gamma_t: 0.25,
        }
    }
}

impl ContactParams {
    /// The Hertz–Mindlin law of disks of one material with Young's modulus
    /// E and Poisson ratio ν, friction μ and no dashpots:
    /// k_n = 4E*/3 with E* = E/(2(1 − ν²)), and k_t = 8G* with
    /// G* = G/(2(2 − ν)), G = E/(2(1 + ν)), so k_t/k_n = 3(1 − ν)/(2 − ν).
    ///
    /// ```
    /// use dem_core::{ContactLaw, ContactParams};
    /// let p = ContactParams::hertz_mindlin(1.0, 0.25, 0.5).unwrap();
    /// assert_eq!(p.law, ContactLaw::HertzMindlin);
    /// assert!((p.kn - 2.0 / (3.0 * (1.0 - 0.0625))).abs() < 1e-15);
    /// assert!((p.kt() - 2.0 / (1.25 * 1.75)).abs() < 1e-15); // 8G*
    /// assert!(ContactParams::hertz_mindlin(1.0, 0.5, 0.5).is_ok());
    /// assert!(ContactParams::hertz_mindlin(1.0, -1.0, 0.5).is_err());
    /// ```
    pub fn hertz_mindlin(young: Real, poisson: Real, mu: Real) -> Result<ContactParams, CoreError> {
        if !(poisson.is_finite() && poisson > -1.0 && poisson <= 0.5) {
            return Err(CoreError::InvalidParameter {
                name: "poisson",
                value: poisson,
                reason: "must be in (−1, 0.5]",
            });
        }
        let e_star = young / (2.0 * (1.0 - poisson * poisson));
        let p = ContactParams {
            law: ContactLaw::HertzMindlin,
            kn: 4.0 * e_star / 3.0,
            kt_ratio: 3.0 * (1.0 - poisson) / (2.0 - poisson),
            mu,
            ..ContactParams::default().without_damping()
        };
        p.validate().map(|()| p)
    }

    /// Tangential stiffness k_t = (k_t/k_n) k_n.
    #[inline]
    pub fn kt(&self) -> Real {
        self.kt_ratio * self.kn
    }

    /// The same law without dashpots (γ_n = γ_t = 0).
    pub fn without_damping(self) -> ContactParams {
        ContactParams {
            gamma_n: 0.0,
            gamma_t: 0.0,
            ..self
        }
    }

    /// Whether the law has no tangential force at all (μ = 0 or k_t = 0).
    #[inline]
    pub fn is_frictionless(&self) -> bool {
        self.mu == 0.0 || self.kt_ratio == 0.0
    }

    /// The stiffness factor s(δ) of the law (see [`ContactLaw`]) for a
    /// contact of overlap δ ≥ 0 between disks of reduced radius R*: 1, or
    /// √(R* δ).
    #[inline]
    pub fn stiffness_factor(&self, overlap: Real, reduced_radius: Real) -> Real {
        match self.law {
            ContactLaw::Linear => 1.0,
            ContactLaw::HertzMindlin => (reduced_radius * overlap).sqrt(),
        }
    }

    /// The tangent stiffnesses (∂f_n/∂δ, ∂f_t/∂ξ) of a contact whose
    /// stiffness factor is s: (k_n, k_t) for the linear law, (3/2 k_n s,
    /// k_t s) for Hertz–Mindlin (f_n = k_n √R* δ^{3/2}).
    ///
    /// ```
    /// use dem_core::ContactParams;
    /// assert_eq!(ContactParams::default().tangent_stiffnesses(0.3), (1.0, 0.5));
    /// let h = ContactParams::hertz_mindlin(1.5, 0.0, 0.5).unwrap();
    /// assert_eq!(h.tangent_stiffnesses(0.1), (1.5 * 0.1, 1.5 * 0.1));
    /// ```
    pub fn tangent_stiffnesses(&self, factor: Real) -> (Real, Real) {
        match self.law {
            ContactLaw::Linear => (self.kn, self.kt()),
            ContactLaw::HertzMindlin => (1.5 * self.kn * factor, self.kt() * factor),
        }
    }

    /// The elastic energy of a contact of overlap δ, reduced radius R* and
    /// tangential spring ξ: ½ k_n δ² + ½ k_t ξ² for the linear law,
    /// (2/5) k_n a δ² + ½ k_t a ξ² with a = √(R* δ) for Hertz–Mindlin
    /// (the work of f_n = k_n a δ from 0 to δ, and of the no-slip spring at
    /// the current a).
    ///
    /// ```
    /// use dem_core::ContactParams;
    /// let p = ContactParams::hertz_mindlin(1.5, 0.0, 0.5).unwrap(); // k_n = 1
    /// // a = √(0.5 · 0.02) = 0.1: (2/5) · 0.1 · 0.02², no spring.
    /// assert!((p.elastic_energy(0.02, 0.5, 0.0) - 1.6e-5).abs() < 1e-18);
    /// ```
    pub fn elastic_energy(&self, overlap: Real, reduced_radius: Real, xi: Real) -> Real {
        let s = self.stiffness_factor(overlap, reduced_radius);
        let normal = match self.law {
            ContactLaw::Linear => 0.5,
            ContactLaw::HertzMindlin => 0.4,
        };
        (normal * self.kn * overlap * overlap + 0.5 * self.kt() * xi * xi) * s
    }

    /// Checks that every parameter is finite and in its domain.
    pub fn validate(&self) -> Result<(), CoreError> {
        let check = |name: &'static str, value: Real, positive: bool| {
            let ok = value.is_finite() && if positive { value > 0.0 } else { value >= 0.0 };
            if ok {
                Ok(())
            } else {
                Err(CoreError::InvalidParameter {
                    name,
                    value,
                    reason: if positive {
                        "must be positive and finite"
                    } else {
                        "must be non-negative and finite"
                    },
                })
            }
        };
        check("kn", self.kn, true)?;
        check("kt_ratio", self.kt_ratio, false)?;
        check("mu", self.mu, false)?;
        check("gamma_n", self.gamma_n, false)?;
        check("gamma_t", self.gamma_t, false)?;
        if let Some(r) = self.rolling {
            check("rolling.kr_ratio", r.kr_ratio, true)?;
            check("rolling.mu_r", r.mu_r, false)?;
        }
        Ok(())
    }

    /// The rolling stiffness k_r = (k_r/k_n) k_n, 0 without rolling
    /// resistance.
    #[inline]
    pub fn kr(&self) -> Real {
        self.rolling.map_or(0.0, |r| r.kr_ratio * self.kn)
    }
}
