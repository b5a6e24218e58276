//! The parameters of the contact law and their domains.

use serde::{Deserialize, Serialize};

use crate::error::CoreError;
use crate::math::Real;

/// Parameters of the contact law. Units: r̄ = 1, k_n = 1, density 1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContactParams {
    /// Normal stiffness k_n. Default 1.
    pub kn: Real,
    /// Tangential to normal stiffness ratio k_t/k_n. Default 0.5.
    pub kt_ratio: Real,
    /// Coulomb friction coefficient μ. Default 0.5.
    pub mu: Real,
    /// Normal damping rate γ_n (force −γ_n m_eff v_n). Default 0.5, as in the
    /// LAMMPS reference runs; relaxers switch dashpots off themselves.
    pub gamma_n: Real,
    /// Tangential damping rate γ_t (force −γ_t m_eff v_t). Default 0.25.
    pub gamma_t: Real,
}

impl Default for ContactParams {
    fn default() -> Self {
        ContactParams {
            kn: 1.0,
            kt_ratio: 0.5,
            mu: 0.5,
            gamma_n: 0.5,
            gamma_t: 0.25,
        }
    }
}

impl ContactParams {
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
        check("gamma_t", self.gamma_t, false)
    }
}
