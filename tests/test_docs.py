"""Every command and example in the documentation runs and prints what the page says.

The convention (README.md and every ``docs/*.md``):

* A fenced block with info string ``console``: a line starting with ``$ `` is a command (a line
  ending in ``\\`` continues on the next one); the lines after it, up to the next command or the
  end of the block, are its expected standard output.  Expected lines must appear, after
  stripping, as whole lines of the actual output in the same order (other lines may come in
  between); blank expected lines and lines that are exactly ``...`` mean nothing.  If the first
  expected line is ``[exit N]`` the command must exit with status N and the remaining expected
  lines are matched against standard error; otherwise the status must be 0.
* ``gclosure ARGS...`` (shlex-split, no shell operators) runs in-process through
  :func:`gclosure.cli.main`; anything else runs through the shell as a subprocess, with this
  interpreter first on ``PATH`` (so ``python`` is the one running the tests), with a timeout.
* A block with info string ``python`` is executed; the python blocks of one page share one
  namespace, in order.  It must not raise (pages put ``assert`` where they state a result).
* Blocks with any other info string (``bash``, ``sh``, ``toml``, ``text``, ``json``, none) are
  for reading and are not run.
* The blocks of one page run with the working directory set to a fresh temporary copy of
  ``docs/`` (README.md's too), so ``examples/wedge.toml`` works and nothing is written into the
  repository.
* ``<!-- slow -->`` on the line before a fence (blank lines between are allowed) marks the block
  slow: it runs only in the ``slow`` test of its page (``pytest -m slow``), which runs every block
  of the page.

One test per page; a failure names the page, the block's line, the command and the mismatch.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shlex
import shutil
import subprocess
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGES = [p for p in [ROOT / "README.md", *sorted(DOCS.glob("*.md"))] if p.is_file()]

SLOW_MARK = "<!-- slow -->"
RUN = ("console", "python")
#: Seconds a subprocess command may take (slow blocks get more).
TIMEOUT = 300
SLOW_TIMEOUT = 3600
_OPERATOR = re.compile(r"[();<>|&]+")


@dataclass(frozen=True)
class Block:
    info: str   # the first word of the info string ("" when none)
    line: int   # 1-based line of the opening fence
    text: str   # the body
    slow: bool


def parse_blocks(text: str) -> list[Block]:
    """The fenced blocks of a Markdown text (backtick or tilde fences, any indentation)."""
    out: list[Block] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        m = re.match(r"^(\s*)(`{3,}|~{3,})(.*)$", lines[i])
        if not m:
            i += 1
            continue
        indent, fence, info = m.group(1), m.group(2), m.group(3).strip()
        prev = next((lines[j].strip() for j in range(i - 1, -1, -1) if lines[j].strip()), "")
        start = i
        body: list[str] = []
        i += 1
        while i < len(lines):
            s = lines[i].strip()
            if s.startswith(fence[0] * len(fence)) and not s.strip(fence[0]):
                break
            body.append(lines[i][len(indent):] if lines[i].startswith(indent) else lines[i])
            i += 1
        out.append(Block(info.split()[0] if info else "", start + 1, "\n".join(body),
                         prev == SLOW_MARK))
        i += 1
    return out


@dataclass(frozen=True)
class Command:
    line: int              # 1-based line in the page
    cmd: str
    expected: list[str]


def parse_console(block: Block) -> list[Command]:
    cmds: list[Command] = []
    cur: tuple[int, str] | None = None
    exp: list[str] = []
    lines = block.text.splitlines()
    k = 0
    while k < len(lines):
        raw = lines[k]
        if raw.lstrip().startswith("$ "):
            if cur is not None:
                cmds.append(Command(cur[0], cur[1], exp))
            line = block.line + 1 + k
            cmd = raw.lstrip()[2:]
            while cmd.endswith("\\") and k + 1 < len(lines):
                k += 1
                cmd = cmd[:-1].rstrip() + " " + lines[k].strip()
            cur, exp = (line, cmd.strip()), []
        elif cur is not None:
            exp.append(raw)
        k += 1
    if cur is not None:
        cmds.append(Command(cur[0], cur[1], exp))
    return cmds


def match(expected: list[str], actual: str) -> str | None:
    """None when the expected lines are an ordered subsequence of the actual lines (stripped),
    else what is missing."""
    got = [a.strip() for a in actual.splitlines()]
    pos = 0
    for e in expected:
        e = e.strip()
        if not e or e == "...":
            continue
        try:
            pos = got.index(e, pos) + 1
        except ValueError:
            after = f" after actual line {pos}: {got[pos - 1]!r}" if pos else ""
            return f"expected line {e!r} not found{after}"
    return None


def run_gclosure(args: list[str]) -> tuple[int, str, str]:
    from gclosure.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(args)
        except SystemExit as exc:  # argparse: bad arguments (2) or --help (0)
            rc = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        except Exception:
            err.write(traceback.format_exc())
            rc = 1
    return int(rc or 0), out.getvalue(), err.getvalue()


def run_shell(cmd: str, cwd: Path, timeout: float) -> tuple[int, str, str]:
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    try:
        r = subprocess.run(cmd, shell=True, cwd=cwd, env=env, capture_output=True, text=True,
                           timeout=timeout)
    except subprocess.TimeoutExpired:
        return 124, "", f"timed out after {timeout:.0f} s"
    return r.returncode, r.stdout, r.stderr


def run_command(c: Command, cwd: Path, timeout: float) -> str | None:
    """Run one console command; None when it behaves as documented, else why not."""
    try:
        words = shlex.split(c.cmd)
    except ValueError as exc:
        return f"cannot split the command: {exc}"
    inproc = bool(words) and words[0] == "gclosure" and not _uses_the_shell(c.cmd)
    if inproc:
        rc, out, err = run_gclosure(words[1:])
    else:
        rc, out, err = run_shell(c.cmd, cwd, timeout)
    exp = list(c.expected)
    first = next((e.strip() for e in exp if e.strip()), "")
    m = re.fullmatch(r"\[exit (\d+)\]", first)
    want = 0
    stream, text = "stdout", out
    if m:
        want = int(m.group(1))
        exp = exp[[e.strip() for e in exp].index(first) + 1:]
        stream, text = "stderr", err
    if rc != want:
        return (f"exit status {rc}, expected {want}\n--- stdout ---\n{_tail(out)}"
                f"\n--- stderr ---\n{_tail(err)}")
    why = match(exp, text)
    if why:
        return f"{why} in {stream}\n--- {stream} ---\n{_tail(text)}"
    return None


def _uses_the_shell(cmd: str) -> bool:
    """Pipes, redirections, ``&&``, ``;``, sub-shells: then the command goes to the shell."""
    lex = shlex.shlex(cmd, posix=True, punctuation_chars=True)
    lex.whitespace_split = True
    return any(_OPERATOR.fullmatch(t) for t in lex)


def _tail(s: str, n: int = 60) -> str:
    lines = s.rstrip().splitlines()
    return "\n".join((["…"] if len(lines) > n else []) + lines[-n:])


def run_python(block: Block, ns: dict, name: str) -> str | None:
    src = "\n" * block.line + block.text  # tracebacks give the page's line numbers
    out = io.StringIO()
    try:
        code = compile(src, name, "exec")
        with contextlib.redirect_stdout(out):
            exec(code, ns)
    except (Exception, SystemExit):
        tb = traceback.format_exc()
        return f"raised\n{tb}\n--- stdout ---\n{_tail(out.getvalue())}"
    return None


def run_page(text: str, name: str, workdir: Path, slow: bool) -> tuple[list[str], int]:
    """Run the blocks of one page in ``workdir``; (failure messages, blocks run).  Without
    ``slow`` the slow blocks are skipped; with it every block runs."""
    failures: list[str] = []
    ns: dict = {"__name__": "__docs__"}
    ran = 0
    old = Path.cwd()
    os.chdir(workdir)
    try:
        for b in parse_blocks(text):
            if b.info not in RUN or (b.slow and not slow):
                continue
            ran += 1
            if b.info == "python":
                why = run_python(b, ns, name)
                if why:
                    failures.append(f"{name}:{b.line}: python block {why}")
                continue
            for c in parse_console(b):
                why = run_command(c, workdir, SLOW_TIMEOUT if b.slow else TIMEOUT)
                if why:
                    failures.append(f"{name}:{c.line}: `{c.cmd}`: {why}")
    finally:
        os.chdir(old)
    return failures, ran


def _copy_docs(tmp: Path) -> Path:
    work = tmp / "docs"
    shutil.copytree(DOCS, work)
    return work


def _rel(p: Path) -> str:
    return str(p.relative_to(ROOT))


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_page(page: Path, tmp_path: Path) -> None:
    failures, _ = run_page(page.read_text(encoding="utf-8"), _rel(page), _copy_docs(tmp_path),
                           slow=False)
    assert not failures, "\n\n".join(failures)


SLOW_PAGES = [p for p in PAGES if any(b.slow and b.info in RUN
                                      for b in parse_blocks(p.read_text(encoding="utf-8")))]


@pytest.mark.slow
@pytest.mark.parametrize("page", SLOW_PAGES, ids=_rel)
def test_page_with_slow_blocks(page: Path, tmp_path: Path) -> None:
    failures, _ = run_page(page.read_text(encoding="utf-8"), _rel(page), _copy_docs(tmp_path),
                           slow=True)
    assert not failures, "\n\n".join(failures)


# ---------------------------------------------------------------------------- the harness itself

SYNTHETIC = """\
# A page

```console
$ gclosure describe floor-box
scenario floor-box: A box on a floor with two pushers: tip it over from its bottom face f2 onto its side f3.
...
  F1   face   of floor      at (+0, +0, +0)  normal (+0, +0, +1)  mu 0.5  (unbounded)
goal:    ECF {(f3,F1)st}  RCF ∅
$ python -c "print('a'); print('b'); print('c')"
a

c
$ gclosure describe no-such
[exit 2]
gclosure: no-such: no such scenario (shipped: corner, corner-small, crate, floor-box, hex-drum, \
step, step-manipulators; or give the path of a .toml file)
```

```python
x = 41
```

```python
assert x + 1 == 42
```

```toml
this = "is not run"
```

```
$ false
```
"""

FAILING = """\
```console
$ python -c "print('a'); print('b')"
b
a
```

```console
$ gclosure describe no-such
```

```console
$ python -c "print('right')"
wrong
```

```python
raise RuntimeError("boom")
```

<!-- slow -->

```python
raise RuntimeError("slow boom")
```
"""


def test_harness_passes_a_correct_page(tmp_path: Path) -> None:
    failures, ran = run_page(SYNTHETIC, "synthetic.md", tmp_path, slow=False)
    assert failures == []
    assert ran == 3


def test_harness_catches_every_kind_of_mismatch(tmp_path: Path) -> None:
    failures, ran = run_page(FAILING, "failing.md", tmp_path, slow=False)
    assert ran == 4  # the slow block is skipped
    assert len(failures) == 4, failures
    order, status, wrong, boom = failures
    assert order.startswith("failing.md:2: `python -c") and "'a' not found" in order
    assert status.startswith("failing.md:8: `gclosure describe no-such`: exit status 2, expected 0")
    assert "'wrong' not found" in wrong
    assert boom.startswith("failing.md:16: python block raised") and "boom" in boom
    assert 'line 17' in boom  # the page's own line number in the traceback
    failures, ran = run_page(FAILING, "failing.md", tmp_path, slow=True)
    assert ran == 5 and "slow boom" in failures[-1]


def test_harness_parsing() -> None:
    blocks = parse_blocks(FAILING)
    assert [(b.info, b.line, b.slow) for b in blocks] == [
        ("console", 1, False), ("console", 7, False), ("console", 11, False),
        ("python", 16, False), ("python", 22, True)]
    cmds = parse_console(Block("console", 10, "$ gclosure count x \\\n    --paths 1\nout\n$ ls", False))
    assert cmds == [Command(11, "gclosure count x --paths 1", ["out"]), Command(14, "ls", [])]
    assert match(["a", "...", "", "c"], "a\nb\n  c  \n") is None
    assert match(["c", "a"], "a\nb\nc\n") is not None
    assert match(["a b"], "a b c\n") is not None  # whole lines, not substrings
