//! The cycle table: one row per specimen, one schema for every run, so that a
//! single glob (`runs/*/cycles.parquet`) loads all runs in Polars, pyarrow or
//! DuckDB. The columns are documented in docs/reference.md; [`SCHEMA`] is the
//! contract and a test holds the written file to it.

use crate::Error;
use engine::record::CycleRecord;
use polars::prelude::*;
use std::path::Path;

/// The columns that are the same for every cycle of a run.
#[derive(Debug, Clone)]
pub struct RunColumns {
    pub run_id: String,
    pub plan_name: String,
    pub plan_hash: String,
    pub program_version: String,
    pub cell: String,
    pub material: String,
    pub tape_batch: Option<String>,
    /// When the run started (ms since the Unix epoch, UTC); cycle times are
    /// this plus the cell's clock.
    pub started_at_ms: i64,
}

/// Column types as the table's contract.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ColumnType {
    Str,
    U32,
    F64,
    Bool,
    /// UTC timestamp, millisecond resolution.
    Timestamp,
}

/// Every column, in order, with its type and whether it may be null.
pub const SCHEMA: &[(&str, ColumnType, bool)] = &[
    ("run_id", ColumnType::Str, false),
    ("plan_name", ColumnType::Str, false),
    ("plan_hash", ColumnType::Str, false),
    ("program_version", ColumnType::Str, false),
    ("cell", ColumnType::Str, false),
    ("material", ColumnType::Str, false),
    ("tape_batch", ColumnType::Str, true),
    ("seq", ColumnType::U32, false),
    ("point", ColumnType::U32, false),
    ("replicate", ColumnType::U32, false),
    ("started_at", ColumnType::Timestamp, false),
    ("ended_at", ColumnType::Timestamp, false),
    ("preheat_s", ColumnType::F64, false),
    ("heating_s", ColumnType::F64, false),
    ("length_mm", ColumnType::F64, false),
    ("l_mm", ColumnType::F64, false),
    ("alpha_deg", ColumnType::F64, false),
    ("beta_target_deg", ColumnType::F64, false),
    ("beta_cmd_deg", ColumnType::F64, false),
    ("measured_l_mm", ColumnType::F64, true),
    ("measured_alpha_deg", ColumnType::F64, true),
    ("measured_beta_deg", ColumnType::F64, true),
    ("measured_alpha_sd_deg", ColumnType::F64, true),
    ("measured_beta_sd_deg", ColumnType::F64, true),
    ("beta_error_deg", ColumnType::F64, true),
    ("ambient_c", ColumnType::F64, true),
    ("status", ColumnType::Str, false),
    ("phase", ColumnType::Str, false),
    ("reason", ColumnType::Str, true),
    ("retried", ColumnType::Bool, false),
];

impl ColumnType {
    pub fn dtype(&self) -> DataType {
        match self {
            ColumnType::Str => DataType::String,
            ColumnType::U32 => DataType::UInt32,
            ColumnType::F64 => DataType::Float64,
            ColumnType::Bool => DataType::Boolean,
            ColumnType::Timestamp => {
                DataType::Datetime(TimeUnit::Milliseconds, Some(TimeZone::UTC))
            }
        }
    }
}

/// The cycles of one run as a frame with [`SCHEMA`].
pub fn cycles_frame(run: &RunColumns, cycles: &[CycleRecord]) -> PolarsResult<DataFrame> {
    let n = cycles.len();
    let constant = |name: &str, v: &str| Column::new(name.into(), vec![v; n]);
    let u32s = |name: &str, f: fn(&CycleRecord) -> u32| {
        Column::new(name.into(), cycles.iter().map(f).collect::<Vec<_>>())
    };
    let f64s = |name: &str, f: fn(&CycleRecord) -> f64| {
        Column::new(name.into(), cycles.iter().map(f).collect::<Vec<_>>())
    };
    let opt = |name: &str, f: fn(&CycleRecord) -> Option<f64>| {
        Column::new(name.into(), cycles.iter().map(f).collect::<Vec<_>>())
    };
    let stamp = |name: &str, f: fn(&CycleRecord) -> f64| -> Column {
        let ms: Vec<i64> = cycles
            .iter()
            .map(|c| run.started_at_ms + (f(c) * 1000.0).round() as i64)
            .collect();
        Series::new(name.into(), ms)
            .into_datetime(TimeUnit::Milliseconds, Some(TimeZone::UTC))
            .into()
    };
    let columns = vec![
        constant("run_id", &run.run_id),
        constant("plan_name", &run.plan_name),
        constant("plan_hash", &run.plan_hash),
        constant("program_version", &run.program_version),
        constant("cell", &run.cell),
        constant("material", &run.material),
        Column::new("tape_batch".into(), vec![run.tape_batch.as_deref(); n]),
        u32s("seq", |c| c.seq),
        u32s("point", |c| c.point),
        u32s("replicate", |c| c.replicate),
        stamp("started_at", |c| c.started_s),
        stamp("ended_at", |c| c.ended_s),
        f64s("preheat_s", |c| c.preheat_s),
        f64s("heating_s", |c| c.heating_s),
        f64s("length_mm", |c| c.length_mm),
        f64s("l_mm", |c| c.l_mm),
        f64s("alpha_deg", |c| c.alpha_deg),
        f64s("beta_target_deg", |c| c.beta_target_deg),
        f64s("beta_cmd_deg", |c| c.beta_cmd_deg),
        opt("measured_l_mm", |c| c.measured_l_mm),
        opt("measured_alpha_deg", |c| c.measured_alpha_deg),
        opt("measured_beta_deg", |c| c.measured_beta_deg),
        opt("measured_alpha_sd_deg", |c| c.measured_alpha_sd_deg),
        opt("measured_beta_sd_deg", |c| c.measured_beta_sd_deg),
        opt("beta_error_deg", |c| c.beta_error_deg),
        opt("ambient_c", |c| c.ambient_c),
        Column::new(
            "status".into(),
            cycles.iter().map(|c| c.status.as_str()).collect::<Vec<_>>(),
        ),
        Column::new(
            "phase".into(),
            cycles.iter().map(|c| c.phase.as_str()).collect::<Vec<_>>(),
        ),
        Column::new(
            "reason".into(),
            cycles
                .iter()
                .map(|c| c.reason.as_deref())
                .collect::<Vec<_>>(),
        ),
        Column::new(
            "retried".into(),
            cycles.iter().map(|c| c.retried).collect::<Vec<_>>(),
        ),
    ];
    let mut df = DataFrame::new(n, columns)?;
    // Columns built from all-null or empty vectors need their declared type.
    for (name, ty, _) in SCHEMA {
        let col = df.column(name)?;
        if col.dtype() != &ty.dtype() {
            let cast = col.cast(&ty.dtype())?;
            df.replace(name, cast)?;
        }
    }
    Ok(df)
}

/// Writes the run's cycle table to `path` (atomically).
pub fn write_cycles(path: &Path, run: &RunColumns, cycles: &[CycleRecord]) -> Result<(), Error> {
    let mut df = cycles_frame(run, cycles)?;
    let mut buf = Vec::new();
    ParquetWriter::new(&mut buf)
        .with_compression(ParquetCompression::Zstd(None))
        .finish(&mut df)?;
    crate::rundir::write_atomic(path, &buf)
}

/// Reads a cycle table back.
pub fn read_cycles(path: &Path) -> Result<DataFrame, Error> {
    let f = std::fs::File::open(path).map_err(crate::io(path))?;
    Ok(ParquetReader::new(f).finish()?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use engine::record::{CycleStatus, Phase};

    fn cycle(seq: u32, measured: bool) -> CycleRecord {
        CycleRecord {
            seq,
            point: seq / 2,
            replicate: seq % 2,
            started_s: 10.0 * seq as f64,
            ended_s: 10.0 * seq as f64 + 9.5,
            preheat_s: 3.0,
            heating_s: 0.5 * seq as f64,
            length_mm: 120.0,
            l_mm: 60.0,
            alpha_deg: 0.0,
            beta_target_deg: -45.0,
            beta_cmd_deg: -45.0,
            measured_l_mm: measured.then_some(60.1),
            measured_alpha_deg: measured.then_some(0.1),
            measured_beta_deg: measured.then_some(-42.0),
            measured_alpha_sd_deg: None,
            measured_beta_sd_deg: None,
            beta_error_deg: measured.then_some(3.0),
            ambient_c: Some(20.0),
            status: if measured {
                CycleStatus::Ok
            } else {
                CycleStatus::Fault
            },
            phase: if measured {
                Phase::Cut
            } else {
                Phase::Preheated
            },
            reason: (!measured).then(|| "robot: test".to_string()),
            retried: !measured,
        }
    }

    fn run() -> RunColumns {
        RunColumns {
            run_id: "r1".into(),
            plan_name: "p".into(),
            plan_hash: "h".into(),
            program_version: "0.1.0".into(),
            cell: "sim".into(),
            material: "TC960".into(),
            tape_batch: None,
            started_at_ms: 1_765_000_000_000,
        }
    }

    fn assert_schema(df: &DataFrame) {
        let names: Vec<&str> = df.get_column_names().iter().map(|s| s.as_str()).collect();
        let want: Vec<&str> = SCHEMA.iter().map(|c| c.0).collect();
        assert_eq!(names, want);
        for (name, ty, _) in SCHEMA {
            assert_eq!(df.column(name).unwrap().dtype(), &ty.dtype(), "{name}");
        }
    }

    #[test]
    fn parquet_round_trips_with_the_schema() {
        let dir = std::env::temp_dir().join(format!("planrun-table-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("cycles.parquet");
        let cycles = vec![cycle(0, true), cycle(1, false), cycle(2, true)];
        write_cycles(&path, &run(), &cycles).unwrap();
        let df = read_cycles(&path).unwrap();
        assert_eq!(df.height(), 3);
        assert_schema(&df);
        let beta = df
            .column("measured_beta_deg")
            .unwrap()
            .f64()
            .unwrap()
            .clone();
        assert_eq!(beta.get(0), Some(-42.0));
        assert_eq!(beta.get(1), None);
        let started = df
            .column("started_at")
            .unwrap()
            .cast(&DataType::Int64)
            .unwrap();
        assert_eq!(
            started.i64().unwrap().get(2),
            Some(1_765_000_000_000 + 20_000)
        );
        let status = df.column("status").unwrap().str().unwrap().clone();
        assert_eq!(status.get(1), Some("fault"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn empty_run_keeps_the_schema() {
        let df = cycles_frame(&run(), &[]).unwrap();
        assert_eq!(df.height(), 0);
        assert_schema(&df);
    }
}
