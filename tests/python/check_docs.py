"""Checks scripts/check_docs.py on small transcripts: what it accepts, and that a changed number,
a failing command or output beyond the shown one fails it, naming the line.

    python3 tests/python/check_docs.py
"""
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent.parent
FENCE = "```"


def check(text):
    with tempfile.TemporaryDirectory() as d:
        doc = Path(d) / "doc.md"
        doc.write_text(text.replace("TMP", d), encoding="utf-8")
        p = subprocess.run([sys.executable, str(ROOT / "scripts" / "check_docs.py"), str(doc)],
                           capture_output=True, text=True, timeout=60)
        return p.returncode, p.stdout, p.stderr


good = f"""# A document

Prose, and a block that is not run:

{FENCE}sh
false
{FENCE}

{FENCE}console
$ printf 'steps 13740\\nwall time 1.23 s\\n' > TMP/out.txt; echo done
done
$ cat TMP/out.txt
steps 13740
wall time [..] s
$ echo one; echo two; echo three; echo noise >&2
one
...
three
$ echo a \\
  b
a b
{FENCE}

Later blocks see earlier files, and Python runs from a heredoc:

{FENCE}console
$ python3 - <<'EOF'
print(open("TMP/out.txt").read().split()[1])
EOF
13740
$ cat <<'EOF' | wc -l

$ not a command: the heredoc's body
EOF
2
$ exit 3
[3]
$ echo "  trailing   "; echo; echo
  trailing
{FENCE}
"""
code, out, err = check(good)
assert code == 0, (out, err)
assert "8 commands, every output as shown" in out, out

code, out, err = check("# Nothing to run\n\n```sh\nfalse\n```\n")
assert code == 0 and "no console transcript" in out, (out, err)

# A changed number fails, at the line of that number, and stops the file.
bad = good.replace("\nsteps 13740\n", "\nsteps 13741\n")
code, out, err = check(bad)
assert code == 1, (out, err)
line = bad.splitlines().index("steps 13741") + 1
assert f"doc.md:{line}: 'steps 13741' is not matched" in err, err
assert "actual (standard output):\n    | steps 13740" in err, err
assert "EOF" not in out, out  # the commands after the failure are not run

# A `...` cannot hide a changed line after it, nor a `[..]` a changed word beside it.
for old, new in (("\nthree\n", "\nfour\n"), ("wall time [..] s", "wall time [..] ms")):
    code, out, err = check(good.replace(old, new))
    assert code == 1 and "is not matched" in err, (old, out, err)

# A failing command fails, with its exit status and standard error.
code, out, err = check(good.replace("$ exit 3\n[3]\n", "$ echo oops >&2; exit 3\n"))
assert code == 1 and "it exited 3, not 0" in err and "oops" in err, (out, err)
code, out, err = check(good.replace("[3]", "[4]"))
assert code == 1 and "it exited 3, not 4" in err, (out, err)

# Output beyond what the document shows fails.
code, out, err = check(good.replace("\na b\n", "\n"))
assert code == 1 and "goes on after the expected lines end" in err, (out, err)

# Malformed transcripts are refused.
code, out, err = check("```console\noutput without a command\n```\n")
assert code == 2 and "before any `$ ` command" in err, (out, err)
code, out, err = check("```console\n$ cat <<EOF\nx\n```\n")
assert code == 2 and "heredoc `EOF` is not closed" in err, (out, err)

print("check_docs: accepted the good transcript, refused 8 altered ones")
