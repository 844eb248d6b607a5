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
from mcap.exceptions import EndOfFile
from mcap.reader import NonSeekingReader, make_reader

run = pathlib.Path(sys.argv[1])
schemas = pathlib.Path(__file__).resolve().parents[2] / "schemas"
tables = run / "analysis"

# Parquet: documented columns, equal row counts in both libraries, the run in every row and in
# the metadata, where each library looks: the footer (polars), the Arrow schema (pyarrow) and
# DataFrame.attrs (pandas). Every channel table is there; an analysis table with no row is not.
run_row = pl.read_parquet(tables / "run.parquet")
assert run_row.height == 1 and run_row["status"][0] == "completed", run_row
run_id = run_row["run_id"][0]
assert len(run_id) == 16 and run_row["thickness_m"][0] > 0, run_row
KEYS = ["crushdem.run_id", "crushdem.scene_sha256", "crushdem.scene_name", "crushdem.seed", "crushdem.crate_version",
        "crushdem.schema_version", "crushdem.writer_version", "crushdem.thickness_m", "crushdem.materials"]
docs = sorted((schemas / "parquet").glob("*.json"))
docs += [d for d in sorted((schemas / "parquet" / "analysis").glob("*.json")) if (tables / f"{d.stem}.parquet").is_file()]
assert len(docs) > 15, docs
for doc in docs:
    name = doc.stem
    want = [f["name"] for f in json.loads(doc.read_text())["fields"]]
    path = tables / f"{name}.parquet"
    df, pdf = pl.read_parquet(path), pd.read_parquet(path)
    assert df.columns == want and want[0] == "run_id", (name, df.columns, want)
    assert list(pdf.columns) == want, (name, list(pdf.columns))
    assert df.height == len(pdf), name
    assert (df["run_id"] == run_id).all(), name

    footer = {k.decode(): v.decode() for k, v in pq.read_metadata(path).metadata.items()}
    arrow = {k.decode(): v.decode() for k, v in pq.read_table(path).schema.metadata.items()}
    polars = pl.read_parquet_metadata(path)
    for key in KEYS:
        assert footer[key] == arrow[key] == polars[key] == pdf.attrs[key], (name, key)
    assert footer["crushdem.run_id"] == run_id and float(footer["crushdem.thickness_m"]) == run_row["thickness_m"][0]
    assert [m["name"] for m in json.loads(footer["crushdem.materials"])] == \
        pl.read_parquet(tables / "materials.parquet")["name"].to_list(), name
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

# A killed run's log: the non-seeking reader returns every complete chunk, and exactly those:
# the particle frames it yields are the whole log's first ones, as many as the chunks that lie
# whole before the cut hold (counted by a walk of the records written here, not by the reader).
def particle_messages_in_whole_chunks(data, cut):
    import struct

    import zstandard

    def records(buf):
        at = 0
        while at + 9 <= len(buf):
            op, n = buf[at], struct.unpack_from("<Q", buf, at + 1)[0]
            if at + 9 + n > len(buf):
                return
            yield op, buf[at + 9 : at + 9 + n], at + 9 + n
            at += 9 + n

    channel, count = None, 0

    def scan(buf):
        nonlocal channel, count
        for op, c, _ in records(buf):
            if op == 0x04:  # Channel: id, schema id, topic
                (tlen,) = struct.unpack_from("<I", c, 4)
                if c[8 : 8 + tlen] == b"/frame/particles":
                    channel = struct.unpack_from("<H", c, 0)[0]
            elif op == 0x05 and struct.unpack_from("<H", c, 0)[0] == channel:
                count += 1

    for op, c, end in records(data[8:cut]):
        if op == 0x04:
            scan(data[8 + end - 9 - len(c) : 8 + end])
        elif op == 0x06:  # Chunk: times, size, CRC, compression, records
            (nlen,) = struct.unpack_from("<I", c, 28)
            comp = c[32 : 32 + nlen]
            (blen,) = struct.unpack_from("<Q", c, 32 + nlen)
            body = c[40 + nlen : 40 + nlen + blen]
            scan(zstandard.ZstdDecompressor().decompressobj().decompress(body) if comp == b"zstd" else body)
    return count


def particle_frames(f, stop_at_cut):
    out = []
    try:
        for _s, channel, message in NonSeekingReader(f, validate_crcs=True).iter_messages(log_time_order=False):
            if channel.topic == "/frame/particles":
                pa.ipc.open_stream(message.data).read_all()
                out.append(message.data)
    except EndOfFile:  # the reader raises at the cut, after the complete chunks (and only then)
        assert stop_at_cut, "the whole log ended early"
    return out


cut = run / "cut.mcap"
data = log.read_bytes()
cut_at = len(data) * 2 // 3
cut.write_bytes(data[:cut_at])
with open(log, "rb") as f:
    whole = particle_frames(f, False)
with open(cut, "rb") as f:
    got = particle_frames(f, True)
expected = particle_messages_in_whole_chunks(data, cut_at)
assert 0 < len(got) == expected, (len(got), expected)
assert got == whole[: len(got)], "the frames of the cut copy differ from the whole log's"
print("truncated mcap", len(got), "particle frames, all those of its whole chunks")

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
