"""An example analysis over every run: load all cycle tables with one glob,
then, per plan and target angle, the mean measured bend and its error against
the heating parameters, and the runs' spread. Run it from the folder that
holds `runs/` (or pass the runs folder):

    python3 examples/analysis.py [RUNS_DIR]
"""
import sys

import polars as pl

runs_dir = sys.argv[1] if len(sys.argv) > 1 else "runs"
cycles = pl.read_parquet(f"{runs_dir}/*/cycles.parquet")

print(f"{cycles.height} specimens in {cycles['run_id'].n_unique()} runs of "
      f"{cycles['plan_name'].n_unique()} plans")
print(cycles.group_by("status").len().sort("status"))

measured = cycles.filter(pl.col("measured_beta_deg").is_not_null())

# The response: measured β against the dose, per plan and target.
response = (
    measured.group_by("plan_name", "beta_target_deg", "preheat_s", "heating_s")
    .agg(
        pl.len().alias("n"),
        pl.col("measured_beta_deg").mean().alias("mean_beta_deg"),
        pl.col("measured_beta_deg").std().alias("sd_beta_deg"),
        pl.col("beta_error_deg").mean().alias("mean_error_deg"),
    )
    .sort("plan_name", "beta_target_deg", "preheat_s", "heating_s")
)
with pl.Config(tbl_rows=40):
    print(response)

# Repeatability: how much the same setting scatters within and across runs.
spread = (
    measured.group_by("plan_name", "beta_target_deg", "preheat_s", "heating_s")
    .agg(pl.col("measured_beta_deg").std().alias("sd"))
    .group_by("plan_name")
    .agg(pl.col("sd").drop_nulls().mean().alias("mean_sd_beta_deg"))
    .sort("plan_name")
)
print(spread)

# Cell time per specimen, from the cycle timestamps.
timing = measured.with_columns(
    ((pl.col("ended_at") - pl.col("started_at")).dt.total_milliseconds() / 1000).alias("cycle_s")
).group_by("plan_name").agg(pl.col("cycle_s").mean().alias("mean_cycle_s")).sort("plan_name")
print(timing)

assert response.height > 0, "no measured specimens"
assert (timing["mean_cycle_s"] > 0).all()
