//! Cells that the type cannot represent safely are errors, never NaN.

use dem_box::{Cell, CellError, CellParams, MAX_FLIP_SHIFT};

#[test]
fn lengths_whose_area_or_inverse_would_not_be_normal_are_rejected() {
    // A 1e-300 cell used to pass: its area underflowed to 0 and its widths
    // were 0/0 = NaN, which slipped through dem-core's size check.
    for l in [1e-300, 1e-150, 1e150, 1e300, f64::MIN_POSITIVE] {
        assert!(
            matches!(
                Cell::square(l),
                Err(CellError::LengthOutOfRange { name: "lx", .. })
            ),
            "square({l}) must be an error"
        );
    }
    assert!(matches!(
        Cell::new(1.0, 1e-200, 0.0),
        Err(CellError::LengthOutOfRange { name: "ly", .. })
    ));
    // At both ends of the range everything derived is a normal number.
    for (lx, ly) in [
        (Cell::MIN_LENGTH, Cell::MIN_LENGTH),
        (Cell::MAX_LENGTH, Cell::MAX_LENGTH),
        (Cell::MIN_LENGTH, Cell::MAX_LENGTH),
        (Cell::MAX_LENGTH, Cell::MIN_LENGTH),
    ] {
        let cell = Cell::new(lx, ly, 0.5 * lx).unwrap();
        assert!(cell.area().is_normal(), "area of {lx} x {ly}");
        let w = cell.widths();
        assert!(
            w.x.is_normal() && w.y.is_normal(),
            "widths {w} of {lx} x {ly}"
        );
        let inv = cell.inverse();
        for v in inv.to_cols_array() {
            assert!(v.is_finite(), "inverse of {lx} x {ly}: {inv}");
        }
        assert!(cell.validate().is_ok());
    }
}

/// Deserialises a cell from its three parameters, as any serde format does
/// (a map of `lx`, `ly`, `tilt`).
fn deserialise(p: CellParams) -> Result<Cell, serde::de::value::Error> {
    use serde::Deserialize;
    use serde::de::value::MapDeserializer;
    let fields = [("lx", p.lx), ("ly", p.ly), ("tilt", p.tilt)];
    Cell::deserialize(MapDeserializer::new(fields.into_iter()))
}

#[test]
fn deserialised_cells_are_checked_like_constructed_ones() {
    let good = Cell::new(3.0, 2.0, -1.2).unwrap();
    let back = deserialise(good.clone().into()).unwrap();
    assert_eq!(back, good);
    assert!(back.validate().is_ok());
    for bad in [
        CellParams {
            lx: 1e-300,
            ly: 1e-300,
            tilt: 0.0,
        },
        CellParams {
            lx: -1.0,
            ly: 1.0,
            tilt: 0.0,
        },
        CellParams {
            lx: 1.0,
            ly: f64::NAN,
            tilt: 0.0,
        },
        CellParams {
            lx: 1.0,
            ly: 1.0,
            tilt: 3.0,
        },
    ] {
        let e = deserialise(bad).expect_err("a bad cell must not deserialise");
        assert!(e.to_string().contains("cell"), "{e}");
    }
}

#[test]
fn deformations_out_of_range_are_errors_and_leave_the_cell_alone() {
    let start = Cell::new(10.0, 8.0, 1.0).unwrap();
    let mut cell = start.clone();
    let e = cell.scale(1e-200).unwrap_err();
    assert!(
        matches!(e, CellError::InvalidDeformation { name: "lambda", .. }),
        "{e}"
    );
    assert!(matches!(
        cell.scale(1e200),
        Err(CellError::InvalidDeformation { name: "lambda", .. })
    ));
    assert!(matches!(
        cell.pure_shear_to_aspect(1e-250),
        Err(CellError::InvalidDeformation { name: "aspect", .. })
    ));
    // A shear step of 1e30 cell lengths used to saturate the flip count and
    // leave a tilt far outside [−lx/2, lx/2] in an unchecked cell.
    let e = cell.simple_shear(1e30).unwrap_err();
    assert!(
        matches!(e, CellError::InvalidDeformation { name: "dgamma", .. }),
        "{e}"
    );
    assert_eq!(cell, start);
    // The largest flip allowed still works and gives a valid cell.
    let dgamma = f64::from(MAX_FLIP_SHIFT) * cell.lx() / cell.ly();
    let map = cell.simple_shear(dgamma).unwrap();
    assert_eq!(map.flip.unwrap().shift, MAX_FLIP_SHIFT);
    assert!(cell.validate().is_ok());
    assert!(cell.tilt().abs() <= 0.5 * cell.lx() * (1.0 + 1e-9));
}
