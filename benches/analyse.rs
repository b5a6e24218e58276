//! What `softshear analyse` costs against the number of contacts: a seeded
//! synthetic contact CSV of 10⁴, 10⁵ and 10⁶ rows (anisotropic exponential
//! normal forces, tangential forces up to 0.15 f_n, uniform orientations,
//! branch vectors of length 2) read, analysed and written out (tables and,
//! with the `figures` feature, figures and report), as the command does.
//! Prints the time of each size and the exponent of a least-squares fit
//! t ∝ rows^k over them (the goal: k ≤ 1.1; the CSV reader was quadratic
//! before its line counter, docs/performance.md).
//!
//! Run: `cargo bench --bench analyse` (or `-- 10000 100000` for other sizes).

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use softshear::AnalysisOptions;
use softshear::contact_data::{ContactDataOptions, analyse_contact_data};

/// A contact CSV of `rows` rows, the same for the same seed.
fn contacts_csv(rows: usize, seed: u64) -> String {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut s = String::with_capacity(rows * 96);
    s.push_str("f_n,f_t,alpha,l_x,l_y\n");
    for _ in 0..rows {
        let alpha = rng.random::<f64>() * std::f64::consts::PI;
        let aniso = 1.0 + 0.3 * (2.0 * (alpha - std::f64::consts::FRAC_PI_4)).cos();
        let f_n = -(1.0 - rng.random::<f64>()).ln() * aniso;
        let f_t = 0.3 * f_n * (rng.random::<f64>() - 0.5);
        let (l_x, l_y) = (2.0 * alpha.cos(), 2.0 * alpha.sin());
        let _ = writeln!(s, "{f_n:?},{f_t:?},{alpha:?},{l_x:?},{l_y:?}");
    }
    s
}

/// Seconds to read, analyse and write out the contacts in `csv`.
fn time_analyse(csv: &Path, out: &Path) -> (f64, f64) {
    let start = Instant::now();
    let analysis = analyse_contact_data(
        csv,
        &ContactDataOptions::default(),
        &AnalysisOptions::default(),
    )
    .expect("the synthetic contacts analyse");
    let analysed = start.elapsed().as_secs_f64();
    softshear::write_results(out, &analysis).expect("the results are written");
    (analysed, start.elapsed().as_secs_f64())
}

/// The slope of the least-squares line through (ln x, ln y).
fn exponent(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (lx, ly): (Vec<f64>, Vec<f64>) = points.iter().map(|&(x, y)| (x.ln(), y.ln())).unzip();
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = lx.iter().map(|x| (x - mx) * (x - mx)).sum();
    sxy / sxx
}

fn main() {
    let sizes: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let sizes = if sizes.is_empty() {
        vec![10_000, 100_000, 1_000_000]
    } else {
        sizes
    };
    let dir = std::env::temp_dir().join(format!("softshear-bench-analyse-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a scratch directory");
    println!(
        "softshear analyse on {} threads: rows, read + analysis (s), with the written results (s)",
        rayon::current_num_threads()
    );
    let mut points = Vec::new();
    for &rows in &sizes {
        let csv = dir.join(format!("contacts_{rows}.csv"));
        std::fs::write(&csv, contacts_csv(rows, 1)).expect("the CSV is written");
        let (analysed, total) = time_analyse(&csv, &dir.join(format!("out_{rows}")));
        println!("{rows:>9} rows  {analysed:8.2} s  {total:8.2} s");
        points.push((rows as f64, total));
    }
    if points.len() > 1 {
        println!("fitted exponent: t ∝ rows^{:.3}", exponent(&points));
    }
    let _ = std::fs::remove_dir_all(&dir);
}
