//! Turning what a caller passes (numpy arrays of any dtype, lists) into checked `f64` data, with
//! errors that name the input and the expected shape.

use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyMapping, PyString};

use crate::errors::{Failure, Result};

/// `obj` as a C-contiguous, aligned float64 array: no copy when it already is one.
pub(crate) fn f64_array<'py>(
    obj: &Bound<'py, PyAny>,
    what: &str,
) -> Result<Bound<'py, PyArrayDyn<f64>>> {
    let py = obj.py();
    let converted = py
        .import("numpy")
        .and_then(|np| np.call_method1("ascontiguousarray", (obj, "float64")))
        .map_err(|e| Failure::Input(format!("{what}: cannot be read as float64 numbers ({e})")))?;
    let array = converted.cast_into::<PyArrayDyn<f64>>().map_err(|_| {
        Failure::Input(format!("{what}: numpy.ascontiguousarray did not give a float64 array"))
    })?;
    if array.is_aligned() {
        return Ok(array);
    }
    // numpy returns a contiguous float64 input as it is even when its data are not aligned
    // (a view at an odd byte offset), and Rust reads no slice from those: a copy is aligned.
    array
        .call_method0("copy")
        .map_err(|e| Failure::Input(format!("{what}: cannot be copied ({e})")))?
        .cast_into::<PyArrayDyn<f64>>()
        .map_err(|_| Failure::Input(format!("{what}: numpy's copy did not give a float64 array")))
}

/// A shape for messages: `(4096, 2)`, with `N` for a free dimension.
fn show(shape: &[Option<usize>]) -> String {
    let dims: Vec<String> =
        shape.iter().map(|d| d.map_or_else(|| "N".to_owned(), |d| d.to_string())).collect();
    if dims.len() == 1 { format!("({},)", dims[0]) } else { format!("({})", dims.join(", ")) }
}

/// Checks that `array` has `expected` shape (`None` matches any length).
pub(crate) fn expect_shape(
    array: &Bound<'_, PyArrayDyn<f64>>,
    expected: &[Option<usize>],
    what: &str,
) -> Result<()> {
    let got = array.shape();
    let ok = got.len() == expected.len()
        && got.iter().zip(expected).all(|(g, e)| e.is_none_or(|e| e == *g));
    if ok {
        Ok(())
    } else {
        let got: Vec<Option<usize>> = got.iter().copied().map(Some).collect();
        Err(Failure::Input(format!(
            "{what}: expected an array of shape {}, got shape {}",
            show(expected),
            show(&got)
        )))
    }
}

/// The values of a checked array (C-contiguous by construction); a state error, not a panic,
/// while Rust code in another thread writes it (a batch's own buffer during its step).
pub(crate) fn values(array: &Bound<'_, PyArrayDyn<f64>>, what: &str) -> Result<Vec<f64>> {
    let ro = array.try_readonly().map_err(|e| Failure::State(format!("{what}: {e}")))?;
    Ok(ro.as_array().iter().copied().collect())
}

/// Checks that every value is finite, naming the first offender's row.
pub(crate) fn finite(values: &[f64], per_row: usize, what: &str) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) if per_row > 1 => Err(Failure::Input(format!(
            "{what}: non-finite value {} at row {}, column {}",
            values[i],
            i / per_row,
            i % per_row
        ))),
        Some(i) => {
            Err(Failure::Input(format!("{what}: non-finite value {} at index {i}", values[i])))
        }
    }
}

/// A point `(x, y)` from any sequence of two finite numbers.
pub(crate) fn point(obj: &Bound<'_, PyAny>, what: &str) -> Result<shield::Vec2> {
    let a = f64_array(obj, what)?;
    expect_shape(&a, &[Some(2)], what)?;
    let v = values(&a, what)?;
    finite(&v, 1, what)?;
    Ok(shield::Vec2::new(v[0], v[1]))
}

/// `k` points from an array of shape `(k, 2)`.
pub(crate) fn points(obj: &Bound<'_, PyAny>, k: usize, what: &str) -> Result<Vec<shield::Vec2>> {
    let a = f64_array(obj, what)?;
    expect_shape(&a, &[Some(k), Some(2)], what)?;
    let v = values(&a, what)?;
    finite(&v, 2, what)?;
    Ok(v.chunks_exact(2).map(|p| shield::Vec2::new(p[0], p[1])).collect())
}

/// The `(key, value)` items of a mapping whose keys must be strings.
pub(crate) fn str_items<'py>(
    map: &Bound<'py, PyMapping>,
    what: &str,
) -> Result<Vec<(String, Bound<'py, PyAny>)>> {
    let items = map.items().map_err(|e| Failure::Input(format!("{what}: {e}")))?;
    let mut out = Vec::new();
    for item in items.iter() {
        let (key, value): (Bound<'py, PyAny>, Bound<'py, PyAny>) =
            item.extract().map_err(|e| Failure::Input(format!("{what}: {e}")))?;
        let name = key
            .cast::<PyString>()
            .map_err(|_| Failure::Input(format!("{what}: key {key} is not a string")))?
            .to_string();
        out.push((name, value));
    }
    Ok(out)
}
