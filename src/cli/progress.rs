//! Progress of a run on the terminal (indicatif), or one line per step when
//! the output is not a terminal (logs of batch jobs).

use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};

use dem_relax::StopReason;

use crate::store::audit::IntegrityEvent;
use crate::store::{CompressionRecord, ShearRecord};
use crate::{Control, Observer};

/// Progress bars of the compression and the shear.
#[derive(Default)]
pub struct Bars {
    compression: Option<ProgressBar>,
    shear: Option<ProgressBar>,
    target: f64,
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

impl Observer for Bars {
    fn compression_start(&mut self, phi: f64, target: f64) {
        self.target = target;
        self.phi0 = phi;
        let bar = ProgressBar::new(1000);
        bar.set_style(
            ProgressStyle::with_template(
                "compress [{elapsed_precise}] {bar:30} ⟨δ⟩ progress {percent}% {msg}",
            )
            .expect("template"),
        );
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
            // Progress: φ towards random close packing (≈ 0.8) first, then
            // log ⟨δ⟩ from 1e-3·target to the target.
            let phi = ((r.packing_fraction - self.phi0) / (0.8 - self.phi0)).clamp(0.0, 1.0);
            let delta = if r.mean_overlap > 0.0 {
                ((r.mean_overlap / self.target).log10() / 3.0 + 1.0).clamp(0.0, 1.0)
            } else {
                0.0
            };
            bar.set_position((1000.0 * (0.7 * phi + 0.3 * delta)) as u64);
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
