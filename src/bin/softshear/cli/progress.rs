//! Progress of a run on the terminal (indicatif), or one line per step when
//! the output is not a terminal (logs of batch jobs).

use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};

use dem_relax::StopReason;

use softshear::CompressionParams;
use softshear::store::audit::IntegrityEvent;
use softshear::store::{CompressionRecord, ShearRecord};
use softshear::{Control, Observer};

/// Progress bars of the compression and the shear.
#[derive(Default)]
pub struct Bars {
    compression: Option<ProgressBar>,
    shear: Option<ProgressBar>,
    /// The compression's parameters: its target and what it is on.
    params: CompressionParams,
    phi0: f64,
}

impl Bars {
    /// Closes the open bar.
    pub fn finish(&mut self) {
        for bar in [self.compression.take(), self.shear.take()]
            .into_iter()
            .flatten()
        {
            bar.finish();
        }
    }
}

/// The compression's progress in thousandths after the step `r`, from
/// packing fraction `phi0`: φ towards random close packing (≈ 0.8) for 70 %,
/// then the log of the target's measure (⟨δ⟩, or p with a target
/// pressure) from 10⁻³ of the target to the target for 30 %.
fn compression_progress(c: &CompressionParams, phi0: f64, r: &CompressionRecord) -> u64 {
    let phi = ((r.packing_fraction - phi0) / (0.8 - phi0)).clamp(0.0, 1.0);
    let measure = c.measure(r.mean_overlap, r.pressure);
    let closeness = if measure > 0.0 {
        ((measure / c.target()).log10() / 3.0 + 1.0).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (1000.0 * (0.7 * phi + 0.3 * closeness)) as u64
}

impl Observer for Bars {
    fn compression_start(&mut self, phi: f64, compression: &CompressionParams) {
        self.params = *compression;
        self.phi0 = phi;
        let bar = ProgressBar::new(1000);
        let template = format!(
            "compress [{{elapsed_precise}}] {{bar:30}} {} progress {{percent}}% {{msg}}",
            compression.target_name()
        );
        bar.set_style(ProgressStyle::with_template(&template).expect("template"));
        bar.set_message(format!("φ = {phi:.4}"));
        bar.enable_steady_tick(Duration::from_millis(500));
        self.compression = Some(bar);
    }
    fn compression_step(&mut self, r: &CompressionRecord) -> Control {
        let line = format!(
            "φ = {:.5}  p = {:.3e}  Z = {:.3}  ⟨δ⟩ = {:.3e}  it = {}{}",
            r.packing_fraction,
            r.pressure,
            r.z_without_rattlers,
            r.mean_overlap,
            r.iterations,
            if r.accepted {
                ""
            } else {
                "  (overshoot, undone)"
            }
        );
        if let Some(bar) = &self.compression {
            bar.set_position(compression_progress(&self.params, self.phi0, r));
            if bar.is_hidden() {
                say!("compression step {}: {line}", r.step);
            } else {
                bar.set_message(line);
            }
        }
        Control::Continue
    }
    fn shear_start(&mut self, done: usize, total: usize) {
        if let Some(bar) = self.compression.take() {
            bar.finish();
        }
        let bar = ProgressBar::new(total as u64);
        bar.set_style(
            ProgressStyle::with_template(
                "shear    [{elapsed_precise}] {bar:30} {pos}/{len} states, ETA {eta}",
            )
            .expect("template"),
        );
        bar.set_position(done as u64);
        self.shear = Some(bar);
    }
    fn shear_state(&mut self, r: &ShearRecord) -> Control {
        let line = format!(
            "γ = {:.5}  p = {:.4e}  τ/p = {:.4}  Z = {:.3}  it = {:5}  residual = {:.1e}",
            r.gamma,
            r.pressure,
            r.stress_ratio,
            r.z_without_rattlers,
            r.iterations,
            r.residual_force.max(r.residual_torque)
        );
        let line = match (r.jammed, r.criterion) {
            (_, Some(StopReason::ForceFloor)) => {
                format!("{line}  (forces at rounding level: unjammed)")
            }
            (false, _) => format!("{line}  (unjammed)"),
            _ => line,
        };
        match &self.shear {
            // A hidden bar (output not a terminal) would swallow the line.
            Some(bar) if !bar.is_hidden() => {
                bar.println(line);
                bar.inc(1);
            }
            Some(bar) => {
                say!("{line}");
                bar.inc(1);
            }
            None => say!("{line}"),
        }
        Control::Continue
    }
    fn integrity(&mut self, event: &IntegrityEvent) {
        let line = format!("warning: {event}");
        match self.shear.as_ref().or(self.compression.as_ref()) {
            Some(bar) if !bar.is_hidden() => bar.suspend(|| eprintln!("{line}")),
            _ => eprintln!("{line}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(phi: f64, mean_overlap: f64, pressure: f64) -> CompressionRecord {
        CompressionRecord {
            step: 1,
            packing_fraction: phi,
            relative_step: 0.01,
            pressure,
            z: 4.0,
            z_without_rattlers: 4.0,
            mean_overlap,
            iterations: 100,
            accepted: true,
        }
    }

    #[test]
    fn compression_progress_follows_the_target_in_use() {
        let overlap = CompressionParams::default(); // ⟨δ⟩ → 1e-2
        let pressure = CompressionParams {
            target_pressure: Some(1e-3),
            ..overlap
        };
        // Within one thousandth (the truncation of rounded products).
        let near = |got: u64, want: u64| assert!(got.abs_diff(want) <= 1, "{got} ≠ {want}");
        // Unjammed halfway to φ = 0.8 from 0.4: 35 %.
        near(
            compression_progress(&overlap, 0.4, &record(0.6, 0.0, 0.0)),
            350,
        );
        // At φ ≥ 0.8, ⟨δ⟩ at 10^-1.5 of its target but p at its target.
        let r = record(0.82, 1e-2 * 10f64.powf(-1.5), 1e-3);
        near(compression_progress(&overlap, 0.4, &r), 850);
        near(compression_progress(&pressure, 0.4, &r), 1000);
    }
}
