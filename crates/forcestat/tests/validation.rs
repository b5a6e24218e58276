//! Samples enter forcestat only finite and with finite sums: values so large
//! that a mean or the stress overflows are typed errors, not zeros and NaNs.

use forcestat::ForcestatError;
use forcestat::anisotropy::fourier_anisotropies;
use forcestat::csv::read_csv;
use forcestat::fit_bin::{
    AngularFitOptions, BinFitOptions, fit_angular_bins_slices, fit_stretched_exp,
};
use forcestat::fit_joint::{JointFitOptions, fit_joint_slices};
use forcestat::histogram::{AngularBinning, angle_histogram, joint_histogram};
use forcestat::sample::{Contact, ContactSet};

fn angles(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| i as f64 * std::f64::consts::PI / n as f64)
        .collect()
}

#[test]
fn forces_whose_sum_overflows_are_an_error_not_nan_anisotropies() {
    // Eight forces of 1e308: the mean was inf, every normalised force 0 and
    // the normal anisotropy NaN, all returned as Ok.
    let e = ContactSet::from_slices(&[1e308; 8], &[0.0; 8], &angles(8)).unwrap_err();
    assert!(
        matches!(
            e,
            ForcestatError::Overflow {
                quantity: "f_n",
                index: 1
            }
        ),
        "{e}"
    );
    let e = ContactSet::from_slices(&[1.0; 8], &[-1e308; 8], &angles(8)).unwrap_err();
    assert!(
        matches!(
            e,
            ForcestatError::Overflow {
                quantity: "|f_t|",
                ..
            }
        ),
        "{e}"
    );
    let contacts: Vec<Contact> = angles(4)
        .into_iter()
        .map(|alpha| Contact {
            f_n: 1e308,
            f_t: 0.0,
            alpha,
            branch: None,
        })
        .collect();
    assert!(matches!(
        ContactSet::from_contacts(&contacts),
        Err(ForcestatError::Overflow { .. })
    ));
    // Large but summable: accepted, and the estimators stay finite.
    let f: Vec<f64> = angles(8)
        .iter()
        .map(|a| 1e306 * (1.0 + 0.4 * (2.0 * a).cos()))
        .collect();
    let s = ContactSet::from_slices(&f, &[0.0; 8], &angles(8)).unwrap();
    let r = fourier_anisotropies(&s).unwrap();
    assert!((r.normal.amplitude - 0.4).abs() < 1e-12, "{:?}", r.normal);
    assert!(
        s.normalised_f_n()
            .unwrap()
            .iter()
            .all(|x| x.is_finite() && *x > 0.0)
    );
}

#[test]
fn branch_vectors_whose_length_or_stress_overflows_are_rejected() {
    // |l| = inf made n = l/|l| = 0: F_n = 0 and α = 0, silently.
    let e = ContactSet::from_vectors(&[[1.0, 0.0]], &[[1.7e308, 1.7e308]]).unwrap_err();
    assert!(
        matches!(e, ForcestatError::InvalidContact { field: "l_x", .. }),
        "{e}"
    );
    let set = ContactSet::from_slices(&[1.0], &[0.0], &[0.0]).unwrap();
    assert!(
        set.clone()
            .with_branch_vectors(&[[1.7e308, 1.7e308]])
            .is_err()
    );
    // F·l overflows: the stress would be inf.
    let big = ContactSet::from_slices(&[1e200, 1e200], &[0.0; 2], &[0.0, 1.0]).unwrap();
    let e = big
        .with_branch_vectors(&[[1e200, 0.0], [0.0, 1e200]])
        .unwrap_err();
    assert!(
        matches!(
            e,
            ForcestatError::Overflow {
                quantity: "F·l",
                ..
            }
        ),
        "{e}"
    );
    // A force vector whose projection overflows.
    let e = ContactSet::from_vectors(&[[1.7e308, 1.7e308]], &[[1.0, 1.0]]).unwrap_err();
    assert!(matches!(e, ForcestatError::InvalidContact { .. }), "{e}");
    // The stress of a valid set over a tiny area overflows the division.
    let s = ContactSet::from_vectors(&[[2.0, 0.0]], &[[1.0, 0.0]]).unwrap();
    assert!(matches!(
        s.stress_tensor(1e-310),
        Err(ForcestatError::InvalidParameter { name: "area", .. })
    ));
}

#[test]
fn csv_rows_at_which_a_sum_overflows_are_named() {
    let csv_error = |text: &str| match read_csv(text.as_bytes()) {
        Err(ForcestatError::Csv { line, field, .. }) => (line, field),
        other => panic!("expected a CSV error, got {other:?}"),
    };
    assert_eq!(
        csv_error("f_n,f_t,alpha\n1e308,0,0\n1e308,0,1\n1,0,2\n"),
        (3, "f_n".into())
    );
    assert_eq!(
        csv_error("# c\nf_n,f_t,alpha\n1,-1e308,0\n1,-1e308,1\n"),
        (4, "f_t".into())
    );
    assert_eq!(
        csv_error("f_n,f_t,alpha,l_x,l_y\n1,0,0,1.7e308,1.7e308\n"),
        (2, "l_x".into())
    );
    assert_eq!(
        csv_error("f_n,f_t,alpha,l_x,l_y\n1e154,0,0,1e154,0\n1e154,0,1,0,1e154\n"),
        (3, "l_x".into())
    );
}

#[test]
fn slices_entering_the_fits_and_angle_histograms_are_checked() {
    let e = fit_stretched_exp(&[1e308; 20], &BinFitOptions::default()).unwrap_err();
    assert!(
        matches!(e, ForcestatError::Overflow { quantity: "f", .. }),
        "{e}"
    );
    let a = angles(200);
    let e = fit_joint_slices(&[1e308; 200], &a, &JointFitOptions::default()).unwrap_err();
    assert!(matches!(e, ForcestatError::Overflow { .. }), "{e}");
    // A NaN orientation used to land in bin 0 silently.
    let mut bad = a.clone();
    bad[7] = f64::NAN;
    let e = angle_histogram(&bad, &AngularBinning::default()).unwrap_err();
    assert!(
        matches!(
            e,
            ForcestatError::InvalidContact {
                index: 7,
                field: "alpha",
                ..
            }
        ),
        "{e}"
    );
    let lin = forcestat::histogram::Binning::Linear {
        min: 0.0,
        max: 2.0,
        bins: 4,
    };
    assert!(joint_histogram(&[1.0; 200], &bad, &lin, &AngularBinning::default()).is_err());
    let e = fit_angular_bins_slices(&[1.0; 200], &bad, &AngularFitOptions::default()).unwrap_err();
    assert!(
        matches!(e, ForcestatError::InvalidContact { index: 7, .. }),
        "{e}"
    );
    let mut inf = vec![1.0; 200];
    inf[3] = f64::INFINITY;
    assert!(fit_angular_bins_slices(&inf, &a, &AngularFitOptions::default()).is_err());
}
