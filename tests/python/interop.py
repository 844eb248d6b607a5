"""Python interop check (CI): every Parquet table loads in polars and pandas with the documented
columns and row counts; MCAP frames decode with the `mcap` package + pyarrow (also from a
truncated copy, as a killed run leaves it); the HDF5 log reads with h5py.

    python3 tests/python/interop.py RUN_DIR [--hdf5]
"""
import json
import pathlib
import sys

import h5py  # noqa: F401  (imported first so a missing package fails loudly)
import pandas as pd
import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq
from mcap.reader import NonSeekingReader, make_reader

run = pathlib.Path(sys.argv[1])
schemas = pathlib.Path(__file__).resolve().parents[2] / "schemas"
tables = run / "analysis"

# Parquet: documented columns, equal row counts in both libraries, run identity in the metadata.
run_row = pl.read_parquet(tables / "run.parquet")
assert run_row.height == 1 and run_row["status"][0] == "completed", run_row
for doc in sorted((schemas / "parquet").glob("*.json")):
    name = doc.stem
    want = [f["name"] for f in json.loads(doc.read_text())["fields"]]
    path = tables / f"{name}.parquet"
    df, pdf = pl.read_parquet(path), pd.read_parquet(path)
    assert df.columns == want, (name, df.columns, want)
    assert list(pdf.columns) == want, (name, list(pdf.columns))
    assert df.height == len(pdf), name


    kv = pq.read_metadata(path).metadata
    for key in (b"crushdem.run_id", b"crushdem.seed", b"crushdem.schema_version"):
        assert kv.get(key), (name, key)
    print(f"{name:20s} {df.height:8d} rows  ok")

particles = pl.read_parquet(tables / "particles.parquet")
frames = particles["step"].n_unique()
n = particles.filter(pl.col("step") == particles["step"].max()).height
assert particles.height == frames * n
assert pq.read_schema(tables / "particles.parquet").field("x_m").metadata[b"unit"] == b"m"


def count_frames(reader):
    counts = {}
    for _schema, channel, message in reader.iter_messages():
        if channel.message_encoding == "arrow.ipc.stream":
            table = pa.ipc.open_stream(message.data).read_all()
            assert table.num_rows >= 0 and "step" in table.column_names
        else:
            rec = json.loads(message.data)
            assert "step" in rec and "sim_time_s" in rec
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


log = run / "run.mcap"
with open(log, "rb") as f:
    r = make_reader(f)
    counts = count_frames(r)
    assert counts["/frame/particles"] == frames, (counts, frames)
    names = [m.name for m in r.iter_metadata()]
    assert names == ["crushdem.run", "crushdem.environment", "crushdem.run_end"], names
print("mcap", counts)

# A killed run's log: the non-seeking reader returns every complete chunk.
cut = run / "cut.mcap"
data = log.read_bytes()
cut.write_bytes(data[: len(data) * 2 // 3])
with open(cut, "rb") as f:
    got = {}
    try:
        for _s, channel, message in NonSeekingReader(f, validate_crcs=True).iter_messages(log_time_order=False):
            if channel.message_encoding == "arrow.ipc.stream":
                pa.ipc.open_stream(message.data).read_all()
            got[channel.topic] = got.get(channel.topic, 0) + 1
    except Exception as e:  # the reader raises at the cut, after the complete chunks
        print("truncated copy ends with:", type(e).__name__)
assert 0 < got.get("/frame/particles", 0) <= frames, got
print("truncated mcap", got)

if "--hdf5" in sys.argv:
    with h5py.File(run / "run.h5", "r") as h:
        idx = h["particles/frame_index"]
        assert len(idx["step"]) == frames
        assert h["particles/x_m"].shape[0] == particles.height
        assert h["particles/x_m"].attrs["unit"] == "m"
        assert h["metadata/crushdem.run_end"].attrs["status"] == "completed"
        x = h["particles/x_m"][:]
        assert (x == particles["x_m"].to_numpy()).all()
    print("hdf5 ok")
print("python interop ok")
