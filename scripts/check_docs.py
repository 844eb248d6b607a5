"""Runs the command transcripts of Markdown files and checks that their output is what the files
show, so a document's numbers stay the ones the code prints.

    python3 scripts/check_docs.py docs/tutorial.md README.md

The convention:

- A transcript is a fenced block whose info string is `console`. Other blocks (`sh`, `toml`,
  `python`, none) are never run: use them for commands too long, or too machine-bound, to check.
- A line starting with `$ ` is a command. It goes on to the next line when it ends with `\`, and
  a heredoc (`<<'EOF'`, `<<EOF`, `<<-EOF`) takes the lines up to its delimiter: a Python snippet
  is written as `$ python3 - <<'EOF'` ... `EOF`, which a reader pastes into bash as it stands.
- Commands are written in full, as a reader pastes them (`cargo run --release --bin simulate --
  ...`, not an alias). Each runs in its own `bash -o pipefail -c` from the repository root, stdin
  empty, in document order across the file: a later command sees the files an earlier one wrote
  (runs/...), not its shell state (`cd`, variables).
- The lines after a command, up to the next `$ ` line or the end of the block, are its expected
  standard output. Standard error is not compared (cargo's own lines and the stage lines go
  there); append `2>&1` to a command to check it too. Trailing spaces and trailing empty lines
  are ignored on both sides.
- In the expected output, a line that is just `...` matches any number of lines (none
  included), and `[..]` inside a line matches any text on that line: use them for wall times,
  rates, paths and revisions, never for a number the prose quotes.
- A command must exit 0, unless its expected output ends with a line `[N]` (N an integer,
  as in cram): then it must exit with N.

A command still running after `--timeout` seconds (3600 by default, room for a first `cargo run`
that builds the crate) is killed and fails. A file without a transcript passes. A failure names
the file and line of the command, the command, the first expected line that did not match, the
expected and the actual output (and the command's standard error), and stops that file (later
commands build on earlier ones); the script exits 1 if any command failed, 2 on a malformed
transcript or a missing file. `--list` prints the commands and their expected outputs without
running them.
"""
import argparse
import functools
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FENCE = re.compile(r"^( {0,3})(`{3,}|~{3,})\s*([^`\s]*)")
HEREDOC = re.compile(r"(?<!<)<<(?!<)(-?)\s*(?:'([^']+)'|\"([^\"]+)\"|([A-Za-z_][A-Za-z0-9_]*))")
EXIT = re.compile(r"^\[(\d+)\]$")


class Malformed(Exception):
    pass


class Command:
    def __init__(self, path, line, text, expected, exit_code):
        self.path, self.line, self.text = path, line, text
        self.expected, self.exit_code = expected, exit_code

    def where(self):
        return f"{self.path}:{self.line}"


def blocks(path, lines):
    """Yields (first line number, body lines) of every `console` block."""
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        indent, fence, info = len(m.group(1)), m.group(2), m.group(3)
        start, body = i + 1, []
        i += 1
        while i < len(lines):
            close = lines[i].strip()
            if close.startswith(fence[0] * len(fence)) and set(close) == {fence[0]}:
                break
            line = lines[i]
            body.append(line[indent:] if line[:indent].strip() == "" else line)
            i += 1
        else:
            raise Malformed(f"{path}:{start}: the block opened here is never closed")
        i += 1
        if info == "console":
            yield start + 1, body


def commands(path):
    text = Path(path).read_text(encoding="utf-8")
    found = []
    for first, body in blocks(path, text.splitlines()):
        j = 0
        while j < len(body):
            if not body[j].startswith("$ "):
                raise Malformed(f"{path}:{first + j}: a transcript line before any `$ ` command: {body[j]!r}")
            line = first + j
            cmd = [body[j][2:]]
            j += 1
            while cmd[-1].endswith("\\") and j < len(body):
                cmd.append(body[j])
                j += 1
            for m in HEREDOC.finditer("\n".join(cmd)):
                strip, word = m.group(1), m.group(2) or m.group(3) or m.group(4)
                while j < len(body) and (body[j].lstrip("\t") if strip else body[j]) != word:
                    cmd.append(body[j])
                    j += 1
                if j == len(body):
                    raise Malformed(f"{path}:{line}: the heredoc `{word}` is not closed in its block")
                cmd.append(body[j])
                j += 1
            expected = []
            while j < len(body) and not body[j].startswith("$ "):
                expected.append(body[j].rstrip())
                j += 1
            while expected and expected[-1] == "":
                expected.pop()
            exit_code = 0
            if expected and EXIT.match(expected[-1]):
                exit_code = int(EXIT.match(expected[-1]).group(1))
                expected.pop()
            found.append(Command(path, line, "\n".join(cmd), expected, exit_code))
    return found


def line_pattern(expected):
    return re.compile(".*".join(re.escape(part) for part in expected.split("[..]")))


def first_mismatch(expected, actual):
    """None when the expected lines match all the actual ones; else (index of the first expected
    line that cannot match, or len(expected) when the actual output goes on)."""
    patterns = [None if e == "..." else line_pattern(e) for e in expected]

    @functools.lru_cache(maxsize=None)
    def ok(i, j):  # can expected[i:] match actual[j:]?
        if i == len(expected):
            return j == len(actual)
        if patterns[i] is None:
            return ok(i + 1, j) or (j < len(actual) and ok(i, j + 1))
        return j < len(actual) and patterns[i].fullmatch(actual[j]) is not None and ok(i + 1, j + 1)

    sys.setrecursionlimit(max(10000, 4 * (len(expected) + len(actual)) + 100))
    if ok(0, 0):
        return None
    # The longest prefix of the expected lines that matches some prefix of the actual ones.
    reach = {0}
    for i, p in enumerate(patterns):
        if p is None:
            nxt = set(range(min(reach), len(actual) + 1))
        else:
            nxt = {j + 1 for j in reach if j < len(actual) and p.fullmatch(actual[j])}
        if not nxt:
            return i
        reach = nxt
    return len(expected)


def run(cmd, timeout):
    proc = subprocess.Popen(
        ["bash", "-o", "pipefail", "-c", cmd.text],
        cwd=ROOT,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        return None, out.decode("utf-8", "replace"), err.decode("utf-8", "replace")
    return proc.returncode, out.decode("utf-8", "replace"), err.decode("utf-8", "replace")


def indented(lines):
    return "".join(f"    | {line}\n" for line in lines) or "    (nothing)\n"


def check(cmd, timeout):
    start = time.monotonic()
    code, out, err = run(cmd, timeout)
    elapsed = time.monotonic() - start
    actual = [line.rstrip() for line in out.splitlines()]
    while actual and actual[-1] == "":
        actual.pop()
    problems = []
    if code is None:
        problems.append(f"it did not end within {timeout} s and was killed")
    elif code != cmd.exit_code:
        problems.append(f"it exited {code}, not {cmd.exit_code}")
    miss = first_mismatch(cmd.expected, actual)
    if miss is not None:
        if miss < len(cmd.expected):
            problems.append(f"its output differs from {cmd.path}:{cmd.line + cmd.text.count(chr(10)) + 1 + miss}: "
                            f"{cmd.expected[miss]!r} is not matched")
        else:
            problems.append("its output goes on after the expected lines end")
    if not problems:
        return elapsed, None
    report = [f"{cmd.where()}: FAILED: " + "; ".join(problems), "  command:", indented(cmd.text.splitlines()).rstrip("\n"),
              "  expected (standard output):", indented(cmd.expected).rstrip("\n"),
              "  actual (standard output):", indented(actual).rstrip("\n")]
    if err.strip():
        report += ["  standard error:", indented(err.rstrip("\n").splitlines()[-40:]).rstrip("\n")]
    return elapsed, "\n".join(report)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("files", nargs="+", help="Markdown files, each run from its first transcript to its last")
    parser.add_argument("--timeout", type=float, default=3600,
                        help="seconds one command may take, a first build included (default 3600)")
    parser.add_argument("--list", action="store_true", help="print the commands and expected outputs, run nothing")
    args = parser.parse_args()
    status = 0
    for path in args.files:
        shown = path
        try:
            cmds = commands(path)
        except OSError as e:
            print(f"{shown}: cannot read it: {e.strerror}", file=sys.stderr)
            status = 2
            continue
        except Malformed as e:
            print(e, file=sys.stderr)
            status = 2
            continue
        for c in cmds:
            c.path = shown
        if args.list:
            for c in cmds:
                print(f"{c.where()}:\n{indented(c.text.splitlines())}  expects:\n{indented(c.expected)}")
            continue
        total = time.monotonic()
        for c in cmds:
            elapsed, failure = check(c, args.timeout)
            first = c.text.splitlines()[0]
            print(f"{c.where()}: $ {first[:90]}{' ...' if len(first) > 90 or chr(10) in c.text else ''}  "
                  f"{'ok' if failure is None else 'FAILED'} ({elapsed:.1f} s)", flush=True)
            if failure is not None:
                print(failure, file=sys.stderr, flush=True)
                status = max(status, 1)
                break
        else:
            print(f"{shown}: {len(cmds)} commands, every output as shown ({time.monotonic() - total:.1f} s)"
                  if cmds else f"{shown}: no console transcript", flush=True)
    return status


if __name__ == "__main__":
    sys.exit(main())
