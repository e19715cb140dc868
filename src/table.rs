//! Column tables written as CSV: the data behind every figure, one header row naming each column
//! with its unit, numbers in the shortest form that reads back to the same `f64`.

use std::path::{Path, PathBuf};

/// Named columns of equal length.
#[derive(Clone, Debug, Default)]
pub struct Table {
    headers: Vec<String>,
    columns: Vec<Vec<f64>>,
}

/// Why a table could not be written.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// Columns of different lengths.
    #[error("table `{table}`: column `{column}` has {got} rows, the first has {expected}")]
    Ragged {
        /// The file stem.
        table: String,
        /// The offending column.
        column: String,
        /// Its length.
        got: usize,
        /// The first column's length.
        expected: usize,
    },
    /// The file could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: csv::Error,
    },
}

impl Table {
    /// An empty table.
    pub fn new() -> Table {
        Table::default()
    }

    /// Appends a column; `header` names it with its unit, e.g. `"x_d (m)"`.
    pub fn col(mut self, header: &str, values: Vec<f64>) -> Table {
        self.headers.push(header.to_string());
        self.columns.push(values);
        self
    }

    /// Pads every column with NaN (an empty field) to the longest one: for tables of runs of
    /// different lengths, a fallen run being shorter.
    pub fn padded(mut self) -> Table {
        let rows = self.columns.iter().map(Vec::len).max().unwrap_or(0);
        for c in &mut self.columns {
            c.resize(rows, f64::NAN);
        }
        self
    }

    /// The number of rows (of the first column).
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// Writes `dir/<stem>.csv` and returns its path.
    pub fn write(&self, dir: &Path, stem: &str) -> Result<PathBuf, TableError> {
        let rows = self.rows();
        for (h, c) in self.headers.iter().zip(&self.columns) {
            if c.len() != rows {
                return Err(TableError::Ragged {
                    table: stem.to_string(),
                    column: h.clone(),
                    got: c.len(),
                    expected: rows,
                });
            }
        }
        let path = dir.join(format!("{stem}.csv"));
        let io = |source| TableError::Io {
            path: path.clone(),
            source,
        };
        let mut w = csv::Writer::from_path(&path).map_err(io)?;
        w.write_record(&self.headers).map_err(io)?;
        let mut record = Vec::with_capacity(self.columns.len());
        for i in 0..rows {
            record.clear();
            record.extend(self.columns.iter().map(|c| number(c[i])));
            w.write_record(&record).map_err(io)?;
        }
        w.flush().map_err(|e| io(e.into()))?;
        Ok(path)
    }
}

/// `f64` as text: shortest round-trip form (`Debug`, which switches to an exponent for tiny and
/// huge values: the pre-actuation tail of Figure 4 reaches 1e-23, which `Display` spells out in
/// 40 digits), integers without a decimal point, and an empty field for NaN (a run that ended
/// early has no value there) so that spreadsheet tools read a gap, not a string.
fn number(x: f64) -> String {
    if x.is_nan() {
        String::new()
    } else if x == x.trunc() && x.abs() < 1e15 {
        format!("{x}")
    } else {
        format!("{x:?}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_header_and_exact_numbers() {
        let dir = std::env::temp_dir().join(format!("upright-table-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let x = vec![0.1, 1.0 / 3.0, f64::NAN];
        let path = Table::new()
            .col("t (s)", vec![0.0, 1.0, 2.0])
            .col("x (m)", x.clone())
            .write(&dir, "demo")
            .unwrap();
        let text = std::fs::read_to_string(path).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next(), Some("t (s),x (m)"));
        let second: f64 = lines
            .nth(1)
            .unwrap()
            .split(',')
            .nth(1)
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(second, x[1]);
        assert_eq!(lines.next(), Some("2,"));
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn tiny_and_huge_values_are_short_and_exact() {
        for x in [2.0698956478607013e-23, -4.2e-7, 6.02e23, 0.1, -3.0] {
            let text = number(x);
            assert!(text.len() <= 24, "{text}");
            assert_eq!(text.parse::<f64>().unwrap(), x);
        }
    }

    #[test]
    fn ragged_columns_are_an_error() {
        let t = Table::new().col("a", vec![1.0]).col("b", vec![]);
        let e = t.write(&std::env::temp_dir(), "never").unwrap_err();
        assert!(e.to_string().contains("column `b` has 0 rows"), "{e}");
    }
}
