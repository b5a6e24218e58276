//! Setting configuration fields by their dotted paths (`FieldEdit`), the one
//! mechanism behind flags, sweep axes and calibration knobs: edits agree with
//! setting the struct's fields directly, `FieldEdit::between` turns one
//! configuration into another, and errors name the field.

use proptest::prelude::*;
use softshear::predictor::Predictor;
use softshear::{Error, FieldEdit, RunConfig, ShearProtocol, SpringLoading};

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Edits by path give the configuration that direct assignment gives.
    #[test]
    fn edits_agree_with_direct_assignment(
        n in 10usize..5_000,
        mu in 0.0f64..1.0,
        mu_c in proptest::option::of(0.0f64..1.0),
        overlap in 1e-4f64..0.05,
        gamma_max in 0.001f64..0.5,
        states in 1usize..200,
        scale in proptest::option::of(0.0f64..2.0),
        simple in any::<bool>(),
    ) {
        let dgamma = gamma_max / states as f64;
        let protocol = if simple { ShearProtocol::SimpleShear } else { ShearProtocol::PureShear };
        let predictor = scale.map(|scale| Predictor { scale, ..Predictor::default() });
        let edited = RunConfig::default()
            .with_fields(&[
                FieldEdit::new("packing.n", n),
                FieldEdit::new("contact.mu", mu),
                FieldEdit::new("compression.mu", mu_c),
                FieldEdit::new("compression.target_overlap", overlap),
                FieldEdit::new("shear.protocol", protocol),
                FieldEdit::new("shear.gamma_max", gamma_max),
                FieldEdit::new("shear.dgamma", dgamma),
                FieldEdit::new("shear.predictor", predictor),
            ])
            .unwrap();
        let mut direct = RunConfig::default();
        direct.packing.n = n;
        direct.contact.mu = mu;
        direct.compression.mu = mu_c;
        direct.compression.target_overlap = overlap;
        direct.shear.protocol = protocol;
        direct.shear.gamma_max = gamma_max;
        direct.shear.dgamma = dgamma;
        direct.shear.predictor = predictor;
        prop_assert_eq!(edited, direct);
    }

    /// The edits between two configurations turn the first into the second,
    /// and there are none from a configuration to itself.
    #[test]
    fn between_turns_one_configuration_into_the_other(
        n in 10usize..5_000,
        mu in 0.0f64..1.0,
        seed in any::<u64>(),
        relaxation_only in any::<bool>(),
        tolerance in 1e-10f64..1e-3,
    ) {
        let from = RunConfig::paper_match();
        let mut to = RunConfig::default();
        to.packing.n = n;
        to.packing.seed = seed;
        to.contact.mu = mu;
        if relaxation_only {
            to.shear.spring_loading = SpringLoading::RelaxationOnly;
        }
        to.relaxer.set_tolerance(tolerance);
        let edits = FieldEdit::between(&from, &to);
        prop_assert_eq!(from.with_fields(&edits).unwrap(), to);
        prop_assert!(FieldEdit::between(&to, &to).is_empty());
    }
}

#[test]
fn the_paper_match_preset_is_four_fields_from_the_defaults() {
    let edits = FieldEdit::between(&RunConfig::default(), &RunConfig::paper_match());
    let paths: Vec<&str> = edits.iter().map(|e| e.path.as_str()).collect();
    assert_eq!(
        paths,
        [
            "compression.mu",
            "compression.target_overlap",
            "packing.n",
            "shear.spring_loading"
        ]
    );
}

#[test]
fn an_unknown_field_is_an_error_naming_it_and_its_neighbours() {
    let e = RunConfig::default()
        .with_fields(&[FieldEdit::new("compression.target_overlapp", 0.01)])
        .unwrap_err();
    match &e {
        Error::Field { path, message } => {
            assert_eq!(path, "compression.target_overlapp");
            assert!(message.contains("unknown field `target_overlapp`"), "{e}");
            let (_, known) = message.split_once("`compression` has ").unwrap();
            let known: Vec<&str> = known.split(", ").collect();
            assert!(known.contains(&"target_overlap"), "{e}");
            // Unset optional fields are fields too.
            assert!(known.contains(&"target_pressure"), "{e}");
        }
        other => panic!("expected Error::Field, got {other:?}"),
    }
    let e = RunConfig::default()
        .with_fields(&[FieldEdit::new("contact.mu.x", 0.1)])
        .unwrap_err();
    assert!(e.to_string().contains("`contact.mu` has no fields"), "{e}");
}

#[test]
fn optional_fields_left_unset_can_be_set() {
    let c = RunConfig::default()
        .with_fields(&[FieldEdit::new("compression.target_pressure", 0.002)])
        .unwrap();
    assert_eq!(c.compression.target_pressure, Some(0.002));
    let mut rolling = RunConfig::default();
    rolling.contact.rolling = Some(softshear::dem_core::RollingResistance {
        kr_ratio: 0.1,
        mu_r: 0.05,
    });
    let c = rolling
        .with_fields(&[FieldEdit::new("compression.rolling", false)])
        .unwrap();
    assert!(!c.compression.rolling);
}

#[test]
fn a_value_of_the_wrong_type_is_an_error_naming_the_edit() {
    let e = RunConfig::default()
        .with_fields(&[FieldEdit::new("packing.n", "many")])
        .unwrap_err();
    assert!(
        matches!(&e, Error::Field { path, .. } if path == "packing.n"),
        "{e:?}"
    );
}

#[test]
fn the_merged_configuration_is_validated_once_and_whole() {
    // Δγ = 0.05 exceeds the default γ_max = 0.03 alone, whichever order.
    let dgamma = FieldEdit::new("shear.dgamma", 0.05);
    let gamma_max = FieldEdit::new("shear.gamma_max", 0.1);
    let e = RunConfig::default()
        .with_fields(std::slice::from_ref(&dgamma))
        .unwrap_err();
    assert!(
        matches!(
            e,
            Error::Config {
                field: "shear.dgamma",
                ..
            }
        ),
        "{e}"
    );
    for edits in [
        [dgamma.clone(), gamma_max.clone()],
        [gamma_max.clone(), dgamma.clone()],
    ] {
        let c = RunConfig::default().with_fields(&edits).unwrap();
        assert_eq!((c.shear.dgamma, c.shear.gamma_max), (0.05, 0.1));
    }
    // A later edit of the same field wins.
    let c = RunConfig::default()
        .with_fields(&[
            FieldEdit::new("contact.mu", 0.1),
            FieldEdit::new("contact.mu", 0.2),
        ])
        .unwrap();
    assert_eq!(c.contact.mu, 0.2);
}
