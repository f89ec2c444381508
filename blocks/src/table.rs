//! Lookup tables, clamped at the edges (no extrapolation).

use thiserror::Error;

/// Why a table was rejected. `axis` is "x", "y" or "z" (the values).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TableError {
    #[error("{axis} axis needs at least 2 points, has {len}")]
    TooShort { axis: &'static str, len: usize },
    #[error("{axis} value {index} is not a finite number ({value})")]
    NotFinite { axis: &'static str, index: usize, value: f64 },
    #[error(
        "{axis} axis must be strictly increasing: point {index} ({value}) is not above the one before ({previous})"
    )]
    NotIncreasing { axis: &'static str, index: usize, value: f64, previous: f64 },
    #[error("expected {expected} {what}, found {found}")]
    Shape { what: &'static str, expected: usize, found: usize },
}

fn check_axis(axis: &'static str, xs: &[f64]) -> Result<(), TableError> {
    if xs.len() < 2 {
        return Err(TableError::TooShort { axis, len: xs.len() });
    }
    check_finite(axis, xs)?;
    for i in 1..xs.len() {
        if xs[i] <= xs[i - 1] {
            return Err(TableError::NotIncreasing { axis, index: i, value: xs[i], previous: xs[i - 1] });
        }
    }
    Ok(())
}

fn check_finite(axis: &'static str, vs: &[f64]) -> Result<(), TableError> {
    match vs.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(TableError::NotFinite { axis, index, value: vs[index] }),
        None => Ok(()),
    }
}

/// Index `i` and weight `w` such that `x` lies between `xs[i]` and `xs[i+1]`
/// at fraction `w` (clamped to `[0, 1]`).
#[inline]
fn locate(xs: &[f64], x: f64) -> (usize, f64) {
    let n = xs.len();
    if x.partial_cmp(&xs[0]) != Some(std::cmp::Ordering::Greater) {
        // at or below the first point, or NaN: clamp to the first point
        return (0, 0.0);
    }
    if x >= xs[n - 1] {
        return (n - 2, 1.0);
    }
    // first index with xs[i] > x, at least 1
    let upper = xs.partition_point(|&v| v <= x);
    let i = upper - 1;
    let w = (x - xs[i]) / (xs[i + 1] - xs[i]);
    (i, w)
}

/// A 1-D table `y(x)`, linear between points, constant beyond the ends.
#[derive(Debug, Clone, PartialEq)]
pub struct Table1d {
    xs: Vec<f64>,
    ys: Vec<f64>,
}

impl Table1d {
    pub fn new(xs: Vec<f64>, ys: Vec<f64>) -> Result<Self, TableError> {
        check_axis("x", &xs)?;
        if ys.len() != xs.len() {
            return Err(TableError::Shape { what: "y values (one per x)", expected: xs.len(), found: ys.len() });
        }
        check_finite("y", &ys)?;
        Ok(Self { xs, ys })
    }

    pub fn xs(&self) -> &[f64] {
        &self.xs
    }

    pub fn ys(&self) -> &[f64] {
        &self.ys
    }

    #[inline]
    pub fn eval(&self, x: f64) -> f64 {
        let (i, w) = locate(&self.xs, x);
        self.ys[i] + w * (self.ys[i + 1] - self.ys[i])
    }
}

/// A 2-D table `z(x, y)`, bilinear, clamped at the edges. `rows[i][j]` is the
/// value at `(xs[i], ys[j])`.
#[derive(Debug, Clone, PartialEq)]
pub struct Table2d {
    xs: Vec<f64>,
    ys: Vec<f64>,
    z: Vec<f64>, // row-major: z[i * ny + j]
}

impl Table2d {
    pub fn new(xs: Vec<f64>, ys: Vec<f64>, rows: &[Vec<f64>]) -> Result<Self, TableError> {
        check_axis("x", &xs)?;
        check_axis("y", &ys)?;
        if rows.len() != xs.len() {
            return Err(TableError::Shape { what: "rows (one per x)", expected: xs.len(), found: rows.len() });
        }
        let mut z = Vec::with_capacity(xs.len() * ys.len());
        for row in rows {
            if row.len() != ys.len() {
                return Err(TableError::Shape {
                    what: "values in a row (one per y)",
                    expected: ys.len(),
                    found: row.len(),
                });
            }
            z.extend_from_slice(row);
        }
        check_finite("z", &z)?;
        Ok(Self { xs, ys, z })
    }

    pub fn xs(&self) -> &[f64] {
        &self.xs
    }

    pub fn ys(&self) -> &[f64] {
        &self.ys
    }

    /// The value at grid point `(xs[i], ys[j])`.
    pub fn at(&self, i: usize, j: usize) -> f64 {
        self.z[i * self.ys.len() + j]
    }

    #[inline]
    pub fn eval(&self, x: f64, y: f64) -> f64 {
        let (i, wx) = locate(&self.xs, x);
        let (j, wy) = locate(&self.ys, y);
        let ny = self.ys.len();
        let z00 = self.z[i * ny + j];
        let z01 = self.z[i * ny + j + 1];
        let z10 = self.z[(i + 1) * ny + j];
        let z11 = self.z[(i + 1) * ny + j + 1];
        let a = z00 + wy * (z01 - z00);
        let b = z10 + wy * (z11 - z10);
        a + wx * (b - a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn table1d_interpolates_and_clamps() {
        let t = Table1d::new(vec![0.0, 1.0, 3.0], vec![10.0, 20.0, 0.0]).unwrap();
        assert_eq!(t.eval(-5.0), 10.0);
        assert_eq!(t.eval(0.0), 10.0);
        assert_eq!(t.eval(0.5), 15.0);
        assert_eq!(t.eval(1.0), 20.0);
        assert_eq!(t.eval(2.0), 10.0);
        assert_eq!(t.eval(3.0), 0.0);
        assert_eq!(t.eval(99.0), 0.0);
        assert_eq!(t.eval(f64::NAN), 10.0);
    }

    #[test]
    fn table1d_rejects_bad_axes() {
        assert!(matches!(Table1d::new(vec![0.0], vec![1.0]), Err(TableError::TooShort { .. })));
        assert!(matches!(
            Table1d::new(vec![0.0, 0.0], vec![1.0, 2.0]),
            Err(TableError::NotIncreasing { index: 1, .. })
        ));
        assert!(matches!(Table1d::new(vec![0.0, f64::NAN], vec![1.0, 2.0]), Err(TableError::NotFinite { .. })));
        assert!(matches!(Table1d::new(vec![0.0, 1.0], vec![1.0]), Err(TableError::Shape { .. })));
        assert!(matches!(
            Table1d::new(vec![0.0, 1.0], vec![1.0, f64::INFINITY]),
            Err(TableError::NotFinite { axis: "y", .. })
        ));
    }

    #[test]
    fn table2d_bilinear_and_clamped() {
        let t = Table2d::new(vec![0.0, 2.0], vec![0.0, 1.0], &[vec![0.0, 1.0], vec![2.0, 3.0]]).unwrap();
        assert_eq!(t.eval(0.0, 0.0), 0.0);
        assert_eq!(t.eval(2.0, 1.0), 3.0);
        assert_eq!(t.eval(1.0, 0.5), 1.5);
        assert_eq!(t.eval(-1.0, -1.0), 0.0);
        assert_eq!(t.eval(10.0, 10.0), 3.0);
        assert_eq!(t.eval(1.0, 10.0), 2.0);
    }

    #[test]
    fn table2d_rejects_ragged_rows() {
        let r = Table2d::new(vec![0.0, 1.0], vec![0.0, 1.0], &[vec![0.0, 1.0], vec![2.0]]);
        assert!(matches!(r, Err(TableError::Shape { .. })));
    }

    proptest! {
        /// A lookup never leaves the range of the table's values.
        #[test]
        fn table1d_output_within_value_range(x in -1e3f64..1e3, ys in proptest::collection::vec(-1e3f64..1e3, 4)) {
            let t = Table1d::new(vec![-10.0, 0.0, 5.0, 20.0], ys.clone()).unwrap();
            let lo = ys.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = ys.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let y = t.eval(x);
            prop_assert!(y >= lo - 1e-9 && y <= hi + 1e-9);
        }

        /// A table built from a linear function reproduces it exactly inside the grid.
        #[test]
        fn table2d_reproduces_bilinear_functions(x in 0.0f64..4.0, y in -2.0f64..2.0, a in -5.0f64..5.0, b in -5.0f64..5.0) {
            let xs = vec![0.0, 1.0, 2.5, 4.0];
            let ys = vec![-2.0, 0.0, 2.0];
            let f = |x: f64, y: f64| 1.0 + a * x + b * y;
            let rows: Vec<Vec<f64>> = xs.iter().map(|&x| ys.iter().map(|&y| f(x, y)).collect()).collect();
            let t = Table2d::new(xs, ys, &rows).unwrap();
            prop_assert!((t.eval(x, y) - f(x, y)).abs() < 1e-9);
        }
    }
}
