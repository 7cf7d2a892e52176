//! Tables of named columns written as parquet, for results that are not
//! cycles (a plan simulation's replicates): the caller names the columns,
//! this layer only knows the format.

use crate::Error;
use polars::prelude::*;
use std::path::Path;

/// One column's values.
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    F64(Vec<Option<f64>>),
    U64(Vec<u64>),
    Str(Vec<String>),
    Bool(Vec<Option<bool>>),
}

/// Columns in order; all of one length.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Table {
    pub columns: Vec<(String, Values)>,
}

impl Table {
    pub fn push(&mut self, name: &str, v: Values) {
        self.columns.push((name.to_string(), v));
    }

    fn frame(&self) -> PolarsResult<DataFrame> {
        let n = self.columns.first().map(|c| len(&c.1)).unwrap_or(0);
        let cols: Vec<Column> = self
            .columns
            .iter()
            .map(|(name, v)| match v {
                Values::F64(x) => Column::new(name.into(), x),
                Values::U64(x) => Column::new(name.into(), x),
                Values::Str(x) => Column::new(name.into(), x),
                Values::Bool(x) => Column::new(name.into(), x),
            })
            .collect();
        let mut df = DataFrame::new(n, cols)?;
        // All-null columns keep their declared type.
        for (name, v) in &self.columns {
            let want = match v {
                Values::F64(_) => DataType::Float64,
                Values::Bool(_) => DataType::Boolean,
                _ => continue,
            };
            let col = df.column(name)?;
            if col.dtype() != &want {
                let cast = col.cast(&want)?;
                df.replace(name, cast)?;
            }
        }
        Ok(df)
    }
}

fn len(v: &Values) -> usize {
    match v {
        Values::F64(x) => x.len(),
        Values::U64(x) => x.len(),
        Values::Str(x) => x.len(),
        Values::Bool(x) => x.len(),
    }
}

/// Writes `table` to `path` as parquet (atomically).
pub fn write(path: &Path, table: &Table) -> Result<(), Error> {
    let mut df = table.frame()?;
    let mut buf = Vec::new();
    ParquetWriter::new(&mut buf)
        .with_compression(ParquetCompression::Zstd(None))
        .finish(&mut df)?;
    crate::rundir::write_atomic(path, &buf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_and_reads_back() {
        let dir = std::env::temp_dir().join(format!("planrun-simtable-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut t = Table::default();
        t.push("replicate", Values::U64(vec![0, 1]));
        t.push("regret", Values::F64(vec![Some(0.5), None]));
        t.push("meets", Values::Bool(vec![None, None]));
        t.push(
            "status",
            Values::Str(vec!["completed".into(), "aborted".into()]),
        );
        let path = dir.join("t.parquet");
        write(&path, &t).unwrap();
        let df = ParquetReader::new(std::fs::File::open(&path).unwrap())
            .finish()
            .unwrap();
        assert_eq!(df.height(), 2);
        assert_eq!(df.column("meets").unwrap().dtype(), &DataType::Boolean);
        assert_eq!(
            df.column("regret").unwrap().f64().unwrap().get(0),
            Some(0.5)
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
