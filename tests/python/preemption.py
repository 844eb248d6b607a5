"""The pre-emption drill: every sweep run's first attempt stopped part way (as a pre-empted job)
and Snakemake's retry resumed it from its checkpoint; its log must hold exactly the messages of the
same run made in one go.

    python3 tests/python/preemption.py DRILL_RESULTS REFERENCE_RESULTS SWEEP_TABLE
"""
import csv
import sys
from pathlib import Path

from mcap.reader import make_reader

drill, ref, table = Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3])
rows = list(csv.DictReader(open(table, newline=""), delimiter="\t"))


def messages(path):
    with open(path, "rb") as f:
        return [(c.topic, m.log_time, m.sequence, bytes(m.data)) for _, c, m in make_reader(f).iter_messages()]


for r in rows:
    d = drill / "sweep" / "runs" / r["run"]
    log = (d / "simulate.log").read_text()
    assert "resuming" in log, f"{r['run']}: the retry did not resume:\n{log}"
    a, b = messages(d / "run.mcap"), messages(ref / "sweep" / "runs" / r["run"] / "run.mcap")
    assert len(a) == len(b) and a == b, f"{r['run']}: {len(a)} vs {len(b)} messages, or they differ"
print(f"pre-emption drill ok: {len(rows)} runs stopped, resubmitted, resumed, and logged what one go logs")
