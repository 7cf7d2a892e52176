"""Loads every run's cycle table under RUNS_DIR with one glob, as analysts do,
and checks that all runs share one schema. Python Polars is required; pyarrow
and DuckDB are checked too when they are installed.

usage: python3 tests/read_runs.py RUNS_DIR EXPECTED_ROWS EXPECTED_RUNS
"""
import glob as globbing
import sys

import polars as pl

runs_dir, rows, runs = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
glob = f"{runs_dir}/*/cycles.parquet"

df = pl.read_parquet(glob)
assert df.height == rows, (df.height, rows)
assert df["run_id"].n_unique() == runs, df["run_id"].unique()
schema = df.schema
assert schema["started_at"] == pl.Datetime("ms", "UTC"), schema["started_at"]
assert schema["seq"] == pl.UInt32, schema["seq"]
for col in ["preheat_s", "heating_s", "beta_target_deg", "beta_cmd_deg", "measured_beta_deg", "beta_error_deg"]:
    assert schema[col] == pl.Float64, (col, schema[col])
ok = df.filter(pl.col("status") == "ok")
err = (ok["measured_beta_deg"] - ok["beta_target_deg"] - ok["beta_error_deg"]).abs().max()
assert err < 1e-9, err
checked = ["polars"]

try:
    import pyarrow.dataset as ds
except ImportError:
    pass
else:
    table = ds.dataset(sorted(globbing.glob(glob)), format="parquet").to_table()
    assert table.num_rows == rows, table.num_rows
    checked.append("pyarrow")

try:
    import duckdb
except ImportError:
    pass
else:
    n = duckdb.connect().execute(f"select count(*) from read_parquet('{glob}')").fetchall()[0][0]
    assert n == rows, n
    checked.append("duckdb")

print(f"read {rows} cycles of {runs} runs with one glob: {', '.join(checked)}")
