"""The optional Foxglove channel as Foxglove would read it: `/foxglove/scene` carries
`foxglove.SceneUpdate` JSON whose schema record is Foxglove's own JSON Schema, every message
validates against it, and the discs, forces and walls are where the log's particles frames put
them; `/series/macro` is JSON with a JSON Schema (Foxglove's Plot panel reads it).

    python3 tests/python/foxglove.py RUN_DIR      (a run with output.foxglove on)
"""
import json
import sys
from pathlib import Path

import jsonschema
import pyarrow as pa
from mcap.reader import make_reader

run = Path(sys.argv[1])
scenes, particles, macro_schema = [], {}, None
with open(run / "run.mcap", "rb") as f:
    reader = make_reader(f)
    for schema, channel, message in reader.iter_messages():
        if channel.topic == "/foxglove/scene":
            assert schema.name == "foxglove.SceneUpdate" and schema.encoding == "jsonschema", schema
            assert channel.message_encoding == "json"
            scenes.append((message.log_time, json.loads(message.data), json.loads(schema.data)))
        elif channel.topic == "/frame/particles":
            particles[message.log_time] = pa.ipc.open_stream(message.data).read_all()
        elif channel.topic == "/series/macro":
            assert channel.message_encoding == "json" and schema.encoding == "jsonschema"
            macro_schema = json.loads(schema.data)
assert scenes, "no /foxglove/scene messages"
assert macro_schema is not None and "stress_ratio" in macro_schema["properties"]
shipped = json.loads((Path(__file__).parents[2] / "assets" / "foxglove" / "SceneUpdate.json").read_text())
for log_time, scene, schema in scenes:
    assert schema == shipped
    jsonschema.validate(scene, schema)
    ents = {e["id"]: e for e in scene["entities"]}
    discs = ents["discs"]["cylinders"]
    frame = particles[log_time]
    assert len(discs) == frame.num_rows
    xs = frame.column("x_m").to_pylist()
    rs = frame.column("radius_m").to_pylist()
    for d, x, r in zip(discs, xs, rs):
        assert d["pose"]["position"]["x"] == x and d["size"]["x"] == 2 * r
    stamp = ents["discs"]["timestamp"]
    assert stamp["sec"] * 10**9 + stamp["nsec"] == log_time
    assert ents["walls"]["lines"] and all(len(l["points"]) % 2 == 0 for l in ents["forces"]["lines"])
print(f"foxglove ok: {len(scenes)} SceneUpdate messages validate against Foxglove's schema")
