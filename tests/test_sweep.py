"""`runner sweep` end to end: the Parquet table read back with pyarrow, a sample equal to
`runner run` of the same scenario, shards that concatenate into the whole table, per-sample
recordings, and bad samples refused before any run."""
import csv

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from rerun.experimental import RrdReader

from rrd_reader import scalar_series

SCENARIO = "scenarios/cart_pendulum.toml"
OUTPUTS = ["plant.z", "plant.beta", "controller.f"]
RECORD = [arg for name in OUTPUTS for arg in ("--record", name)]
BETA_REF = 3.1415926535897931  # the scenario's controller.beta_ref


def write_samples(path, rows):
    path.write_text("controller.beta_ref,plant.M\n" + "".join(f"{b!r},{m!r}\n" for b, m in rows))
    return path


def sweep(run_runner, *args):
    result = run_runner("sweep", SCENARIO, *RECORD, *args)
    assert result.returncode == 0, result.stderr
    return result


def test_the_table_has_one_row_per_sample_and_matches_runner_run(run_runner, tmp_path):
    samples = write_samples(tmp_path / "samples.csv", [(BETA_REF, 1.0), (3.0, 1.0), (BETA_REF, 2.0)])
    out = tmp_path / "results.parquet"
    result = sweep(run_runner, "--samples", samples, "--output", out, "--jobs", "2")
    assert "3 samples: 3 ok" in result.stderr
    table = pq.read_table(out)
    assert table.column_names == ["sample", "controller.beta_ref", "plant.M", "status", "message",
                                  "t_end", *OUTPUTS]
    assert table.schema.field("sample").type == pa.uint64()
    assert table.schema.field("plant.z").type == pa.float64()
    rows = table.to_pylist()
    assert [r["sample"] for r in rows] == [0, 1, 2]
    assert [r["status"] for r in rows] == ["ok"] * 3
    assert all(r["t_end"] == 15.0 for r in rows)

    # Sample 0 is the scenario as written (its default M = 1 kg is set again): `runner run`
    # gives the same final values, bit for bit (the CSV holds shortest round-trip text).
    run = run_runner("run", SCENARIO, "--csv", tmp_path / "run.csv", "-o", tmp_path / "run.rrd")
    assert run.returncode == 0, run.stderr
    with open(tmp_path / "run.csv") as f:
        last = list(csv.DictReader(f))[-1]
    assert float(last["time"]) == 15.0
    for name in OUTPUTS:
        assert rows[0][name] == float(last[name]), name
    # The other samples differ from it.
    assert rows[1]["plant.beta"] != rows[0]["plant.beta"]
    assert rows[2]["plant.z"] != rows[0]["plant.z"]


def test_shards_concatenate_into_the_whole_table(run_runner, tmp_path):
    grid = ["--grid", "controller.K_beta=-80:-40:3", "--grid", "plant.M=0.8:1.2:2"]
    whole = tmp_path / "whole.parquet"
    sweep(run_runner, *grid, "--output", whole, "--jobs", "2")
    parts = []
    for i in range(4):
        part = tmp_path / f"part{i}.parquet"
        sweep(run_runner, *grid, "--output", part, "--jobs", "1", "--shard", f"{i}/4")
        parts.append(pq.read_table(part))
    whole = pq.read_table(whole)
    assert whole.num_rows == 6
    assert pa.concat_tables(parts).equals(whole)
    # The grid: the first axis varies slowest, both ends included.
    assert whole.column("controller.K_beta").to_pylist() == [-80.0, -80.0, -60.0, -60.0, -40.0, -40.0]
    assert whole.column("plant.M").to_pylist() == [0.8, 1.2] * 3


def test_a_failing_sample_is_a_row_with_its_message(run_runner, tmp_path):
    samples = write_samples(tmp_path / "samples.csv", [(BETA_REF, 1.0), (BETA_REF, -1.0)])
    out = tmp_path / "results.parquet"
    result = sweep(run_runner, "--samples", samples, "--output", out)
    assert "1 ok, 0 terminated, 1 error" in result.stderr
    rows = pq.read_table(out).to_pylist()
    assert [r["status"] for r in rows] == ["ok", "error"]
    assert "M must be > 0" in rows[1]["message"]


def test_each_sample_gets_its_own_recording(run_runner, tmp_path):
    samples = write_samples(tmp_path / "samples.csv", [(BETA_REF, 1.0), (3.0, 1.0)])
    rrd = tmp_path / "rrd"
    sweep(run_runner, "--samples", samples, "--output", tmp_path / "r.parquet", "--rrd-dir", rrd)
    files = sorted(p.name for p in rrd.iterdir())
    assert files == ["sample_0.rrd", "sample_1.rrd"]
    # One application (the scenario's name), two recordings: the viewer overlays them.
    stores = [RrdReader(rrd / f).recordings() for f in files]
    assert [len(s) for s in stores] == [1, 1]
    assert {s[0].application_id for s in stores} == {"cart_pendulum"}
    assert stores[0][0].recording_id != stores[1][0].recording_id
    # Each holds its own run: the final angles differ as the samples' do.
    beta = [scalar_series(rrd / f, "/plant/beta")[1][-1] for f in files]
    table = pq.read_table(tmp_path / "r.parquet")
    assert beta == table.column("plant.beta").to_pylist()


@pytest.mark.parametrize("args, expected", [
    (["--grid", "plant.MM=1:2:3"], "no variable 'MM'"),
    (["--grid", "cart.M=1:2:3"], "unknown instance 'cart'"),
    (["--grid", "plant.M=1:2"], "NAME=START:STOP:COUNT"),
    (["--grid", "plant.M=1:2:0"], "count of at least 1"),
    (["--random", "plant.M=1:2"], "--count"),
    (["--grid", "plant.M=1:2:3", "--random", "plant.D=0:1", "--count", "2"], "one way only"),
    ([], "no samples"),
    (["--grid", "plant.M=1:2:3", "--shard", "4/4"], "0 <= I < N"),
])
def test_bad_samples_are_refused_before_any_run(run_runner, tmp_path, args, expected):
    out = tmp_path / "results.parquet"
    rrd = tmp_path / "rrd"
    result = run_runner("sweep", SCENARIO, *args, "--output", out, "--rrd-dir", rrd)
    assert result.returncode != 0
    assert expected in result.stderr, result.stderr
    assert not out.exists() and not rrd.exists()


def test_unequal_rows_in_the_samples_file_name_the_line(run_runner, tmp_path):
    samples = tmp_path / "samples.csv"
    samples.write_text("plant.M,plant.D\n1.0,0.1\n2.0\n")
    result = run_runner("sweep", SCENARIO, "--samples", samples, "--output", tmp_path / "r.parquet")
    assert result.returncode != 0
    assert "line 3" in result.stderr and "samples.csv" in result.stderr, result.stderr
