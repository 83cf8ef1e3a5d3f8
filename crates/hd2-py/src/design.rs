//! `hd2.design`'s native half: the design space, samples, scores and the Pareto front of
//! `hd2_core::design` (Python keeps only the Dask mapping).

use hd2_core::design::{self, DesignParameter, DesignSpace, ParameterSpec, ScoreOptions};
use hd2_core::device::Hd2Dimensions;
use pyo3::prelude::*;

/// One parameter's spec from Python: a `(lo, hi)` tuple is a range, anything else a list of
/// values.
fn spec(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<(DesignParameter, ParameterSpec)> {
    let p: DesignParameter = name
        .parse()
        .map_err(|e| crate::errors::invalid(format!("{e}")))?;
    let is_tuple = obj.is_instance_of::<pyo3::types::PyTuple>();
    let spec = if is_tuple && obj.len().ok() == Some(2) {
        let (lo, hi): (f64, f64) = obj.extract().map_err(|_| {
            crate::errors::invalid(format!("{name}: a range is a (lo, hi) pair of numbers"))
        })?;
        ParameterSpec::Range { lo, hi }
    } else {
        let values: Vec<f64> = obj.extract().map_err(|_| {
            crate::errors::invalid(format!("{name}: give a (lo, hi) range or a list of values"))
        })?;
        ParameterSpec::Values(values)
    };
    Ok((p, spec))
}

fn space(parameters: Vec<(String, Bound<'_, PyAny>)>) -> PyResult<DesignSpace> {
    let specs = parameters
        .iter()
        .map(|(n, o)| spec(n, o))
        .collect::<PyResult<_>>()?;
    DesignSpace::new(Hd2Dimensions::default(), specs)
        .map_err(|e| crate::errors::invalid(e.to_string()))
}

/// The varied parameters of each design, as `{name: value}` in the order given.
fn named(space: &DesignSpace, designs: &[Hd2Dimensions]) -> Vec<Vec<(String, f64)>> {
    designs
        .iter()
        .map(|d| {
            space
                .specs()
                .iter()
                .map(|(p, _)| (p.to_string(), p.get(d)))
                .collect()
        })
        .collect()
}

/// Every combination of the listed values: `parameters` is `[(name, values)]` in order.
#[pyfunction]
pub fn design_grid(
    parameters: Vec<(String, Bound<'_, PyAny>)>,
) -> PyResult<Vec<Vec<(String, f64)>>> {
    let s = space(parameters)?;
    let g = s
        .grid()
        .map_err(|e| crate::errors::invalid(e.to_string()))?;
    Ok(named(&s, &g))
}

/// `n` random designs from `seed` (the generator of `hd2 design --samples`).
#[pyfunction]
pub fn design_samples(
    parameters: Vec<(String, Bound<'_, PyAny>)>,
    n: usize,
    seed: u64,
) -> PyResult<Vec<Vec<(String, f64)>>> {
    let s = space(parameters)?;
    let d = s
        .samples(n, seed)
        .map_err(|e| crate::errors::invalid(e.to_string()))?;
    Ok(named(&s, &d))
}

/// The score of one design (`{name: value}` over the preset's dimensions) as a dict.
#[pyfunction]
#[pyo3(signature = (design, half_extent = 0.16, resolution = 0.04, threshold = 20.0))]
pub fn design_score<'py>(
    py: Python<'py>,
    design: Vec<(String, f64)>,
    half_extent: f64,
    resolution: f64,
    threshold: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let mut d = Hd2Dimensions::default();
    for (name, value) in &design {
        let p: DesignParameter = name
            .parse()
            .map_err(|e| crate::errors::invalid(format!("{e}")))?;
        p.set(&mut d, *value);
    }
    let options = ScoreOptions {
        half_extent,
        resolution,
        threshold,
    };
    options
        .validate()
        .map_err(|e| crate::errors::invalid(e.to_string()))?;
    let s = py.detach(|| design::score(d, &options));
    Ok(pythonize::pythonize(py, &s)?)
}

/// Indices of the Pareto front of `(x, y)` points (larger is better), by decreasing x.
#[pyfunction]
pub fn pareto_front(points: Vec<(f64, f64)>) -> Vec<usize> {
    design::pareto_front(&points)
}
