//! The paper's headline numbers and a distance of a run from them.
//!
//! From "Anisotropy of force distributions in sheared soft particle
//! systems" (20 000 disks, pure shear): τ/p = 0.167 tanh(γ/0.005);
//! a_b = 0.51 tanh(124.5 γ) from the joint fits; a_t about an order of
//! magnitude below a_n (read as a_t/a_n = 0.1); the joint fit's δ "slightly
//! below 2" at large γ (read as 1.9).

/// The paper's value of each number [`distance`] compares.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperNumbers {
    /// τ/p = m tanh(γ/γ₀): m.
    pub m: f64,
    /// τ/p = m tanh(γ/γ₀): γ₀.
    pub gamma0: f64,
    /// a_b = m tanh(nγ): m.
    pub ab_m: f64,
    /// a_b = m tanh(nγ): n.
    pub ab_n: f64,
    /// a_t/a_n at saturation.
    pub at_over_an: f64,
    /// δ of the joint fit at saturation.
    pub delta: f64,
}

/// The paper's numbers.
pub const PAPER: PaperNumbers = PaperNumbers {
    m: 0.167,
    gamma0: 0.005,
    ab_m: 0.51,
    ab_n: 124.5,
    at_over_an: 0.1,
    delta: 1.9,
};

impl PaperNumbers {
    /// The numbers in a fixed order (m, γ₀, a_b m, a_b n, a_t/a_n, δ).
    pub fn values(&self) -> [f64; 6] {
        [
            self.m,
            self.gamma0,
            self.ab_m,
            self.ab_n,
            self.at_over_an,
            self.delta,
        ]
    }
}

/// Distance of `run` from the paper: the rms of the relative deviations
/// D = √((1/6) Σ_k ((q_k − P_k)/P_k)²) over the six numbers; NaN if any
/// number is missing (a failed fit).
///
/// ```
/// use softshear::paper::{PAPER, PaperNumbers, distance};
/// assert_eq!(distance(&PAPER), 0.0);
/// let off = PaperNumbers { gamma0: 0.01, ..PAPER }; // γ₀ twice the paper's
/// assert!((distance(&off) - (1.0f64 / 6.0).sqrt()).abs() < 1e-15);
/// ```
pub fn distance(run: &PaperNumbers) -> f64 {
    let sq: f64 = run
        .values()
        .iter()
        .zip(PAPER.values())
        .map(|(q, p)| ((q - p) / p).powi(2))
        .sum();
    (sq / 6.0).sqrt()
}
