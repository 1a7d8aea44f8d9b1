"""Every shell command block of README.md and docs/*.md works on a fresh clone.

A shell block is a fenced block tagged ``bash``. It is run, unless the last line before its
opening fence is a marker naming why not::

    <!-- not run by tests/test_readme.py: needs a live DDS graph (play publishes into it) -->

Each run block is one ``bash -euo pipefail`` script in a fresh clone: a temporary folder that
holds a copy of every file git tracks (``bags``, ``bha_advisor``, ``tests``...) and a link to
the clone's ``.venv``, so the documented relative paths work, a file that is only in this
checkout (an output, an untracked bag) is not there, and every output lands in the copy. A block passes
when it exits with status 0 and prints no traceback. The blocks not run are listed with
their reasons on the terminal (``test_blocks_not_run_are_listed_with_a_reason``), and the
``bha-advisor`` command lines in them are still parsed by the real argument parser, so a
stale option fails there too. A fenced block without the ``bash`` tag that holds a command
fails the listing test: it would be neither run nor listed.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest

from bha_advisor.cli import build_parser
from bha_advisor.params.table import defaults

REPO = Path(__file__).resolve().parents[1]
DOCUMENTS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
SHELL_TAG = "bash"
NOT_RUN = re.compile(r"^<!-- not run by tests/test_readme\.py:(?P<reason>.*)-->\s*$")
OUTPUT_OF = re.compile(r"^<!-- output of: (?P<command>.*\S)\s*-->\s*$")
FENCE = re.compile(r"^(?P<indent>\s*)```(?P<tag>[\w+-]*)\s*$")
COMMAND_START = re.compile(r"^\s*(\S+=\S+\s+)*(\.venv/bin/|make\s)")  # a line that runs something
BLOCK_TIMEOUT_S = 900.0  # a hang guard only: a block that never returns fails instead of blocking
VENV = ".venv"
NODE_COMMAND = "bha_advisor_node"
LAYERS = "model|well|twin|io|params|msgs|bag|importers|rig|jobs|view|ros"
# A file the documents name in backticks: `bha_advisor/io/atomic.py`, `twin/limits.py`,
# `io/atomic.sweep_stale` (a module and a name in it), `tests/test_cli.py`, `bags/README.md`.
TOP = "tests|bench|tools|bags|msg_defs|launch|docs"
NAMED_PATH = re.compile(rf"`((?:bha_advisor/)?(?:{LAYERS}|{TOP})/[\w./-]+)`")


@dataclass(frozen=True)
class Block:
    """One fenced block: where it is, its tag, its text and, if not run, why."""

    document: str
    line: int  # 1-based line of the opening fence
    tag: str
    text: str
    reason: str | None  # None: run by the test; "" would be a marker without a reason
    output_of: str | None = None  # the command whose output this block shows, if marked

    @property
    def name(self) -> str:
        return f"{self.document}:{self.line}"


def blocks_of(path: Path) -> list[Block]:
    """The fenced blocks of one markdown file, with the marker line before each."""
    lines = path.read_text(encoding="utf-8").splitlines()
    found: list[Block] = []
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        start, indent = i, len(m["indent"])
        i += 1
        body: list[str] = []
        while i < len(lines) and not re.match(r"^\s*```\s*$", lines[i]):
            body.append(lines[i][indent:] if lines[i][:indent].isspace() else lines[i])
            i += 1
        i += 1
        before = next((ln.strip() for ln in reversed(lines[:start]) if ln.strip()), "")
        marker, shown = NOT_RUN.match(before), OUTPUT_OF.match(before)
        found.append(Block(str(path.relative_to(REPO)), start + 1, m["tag"], "\n".join(body) + "\n",
                           None if marker is None else marker["reason"].strip(),
                           None if shown is None else shown["command"]))
    return found


ALL_BLOCKS = [b for doc in DOCUMENTS for b in blocks_of(doc)]
SHELL_BLOCKS = [b for b in ALL_BLOCKS if b.tag == SHELL_TAG]
RUN_BLOCKS = [b for b in SHELL_BLOCKS if b.reason is None]
LISTED_BLOCKS = [b for b in SHELL_BLOCKS if b.reason is not None]
OUTPUT_BLOCKS = [b for b in ALL_BLOCKS if b.output_of is not None]


def logical_lines(text: str) -> list[str]:
    """The block's lines with backslash continuations joined."""
    return text.replace("\\\n", " ").splitlines()


def commands_of(block: Block, program: str) -> list[list[str]]:
    """The argument lists of every call of ``program`` in the block (env assignments dropped;
    optional ``[...]`` groups of a synopsis taken as given)."""
    calls = []
    for line in logical_lines(block.text):
        for part in re.split(r"&&|\|\||;|\|(?!\|)", line.replace("[", " ").replace("]", " ")):
            words = shlex.split(part, comments=True)
            while words and re.fullmatch(r"\w+=\S*", words[0]):
                words = words[1:]
            if words and Path(words[0]).name == program:
                calls.append([w for w in words[1:] if w != "&"])
    return calls


def tracked_files() -> list[str]:
    """The files git tracks in this clone (what a fresh clone holds)."""
    res = subprocess.run(["git", "-C", str(REPO), "ls-files", "-z"], capture_output=True, check=True)
    return [name for name in res.stdout.decode().split("\0") if name]


def workdir(tmp: Path) -> Path:
    """A fresh clone in ``tmp``: the tracked files copied, the clone's .venv linked."""
    for name in tracked_files():
        if not (REPO / name).is_file():  # deleted in this checkout, not yet committed
            continue
        (tmp / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / name, tmp / name)
    (tmp / VENV).symlink_to(REPO / VENV)
    return tmp


def test_the_documents_have_blocks_to_run_and_read() -> None:
    """The extraction can fail: README's tour is found and run, the live blocks are listed."""
    assert any(b.document == "README.md" and ".venv/bin/bha-advisor replay" in b.text for b in RUN_BLOCKS)
    assert any(b.document == "README.md" for b in LISTED_BLOCKS)
    assert len(RUN_BLOCKS) >= 5 and len(LISTED_BLOCKS) >= 5
    assert "README.md" in tracked_files() and not any(n.startswith(f"{VENV}/") for n in tracked_files())
    assert any(b.document == "README.md" for b in OUTPUT_BLOCKS)


def path_exists(named: str) -> bool:
    """Whether a path named in a document is in the clone (as given, under bha_advisor/, or as
    ``module.name`` of a module there)."""
    for path in (named, f"bha_advisor/{named}"):
        module = re.fullmatch(r"(.*/\w+)\.\w+", path)
        if (REPO / path).exists() or (module is not None and (REPO / f"{module[1]}.py").is_file()):
            return True
    return False


def test_every_path_the_documents_name_exists() -> None:
    """A module moved or removed leaves no stale path in README.md or docs/."""
    named = [(f"{doc.relative_to(REPO)}:{n}", m[1]) for doc in DOCUMENTS
             for n, line in enumerate(doc.read_text(encoding="utf-8").splitlines(), 1)
             for m in NAMED_PATH.finditer(line)]
    assert len(named) >= 20  # the pattern finds them
    assert path_exists("io/atomic.sweep_stale") and not path_exists("io/bulk.py")
    missing = [f"{where}: {path}" for where, path in named if not path_exists(path)]
    assert not missing, "\n".join(missing)


@pytest.mark.parametrize("block", OUTPUT_BLOCKS, ids=[b.name for b in OUTPUT_BLOCKS])
def test_an_example_output_is_what_its_command_prints(block: Block, tmp_path: Path) -> None:
    """A block marked ``<!-- output of: CMD -->`` is a run of lines that CMD prints, verbatim."""
    res = subprocess.run(["bash", "-euo", "pipefail", "-c", block.output_of or ""], cwd=workdir(tmp_path),
                         text=True, capture_output=True, timeout=BLOCK_TIMEOUT_S, check=False)
    assert res.returncode == 0, res.stderr
    shown, printed = block.text.splitlines(), res.stdout.splitlines()
    assert shown and any(printed[k:k + len(shown)] == shown for k in range(len(printed))), \
        f"{block.name}: not in the output of {block.output_of}:\n{res.stdout}"


def test_blocks_not_run_are_listed_with_a_reason(capsys: pytest.CaptureFixture[str]) -> None:
    """Every block not run says why; each is listed on the terminal with its reason; every
    ``bha-advisor`` call in it parses; a node's ``-p`` names are the node's parameters."""
    problems = []
    for b in ALL_BLOCKS:
        if b.tag != SHELL_TAG and any(COMMAND_START.match(ln) for ln in b.text.splitlines()):
            problems.append(f"{b.name}: a command in a block tagged {b.tag!r}, not {SHELL_TAG!r}")
    for b in SHELL_BLOCKS:
        if b.reason is not None and not b.reason:
            problems.append(f"{b.name}: a 'not run' marker without a reason")
    parser = build_parser()
    node_params = set(defaults())
    for b in LISTED_BLOCKS:
        for argv in commands_of(b, "bha-advisor"):
            try:
                parser.parse_args(argv)
            except SystemExit as exc:
                problems.append(f"{b.name}: bha-advisor {shlex.join(argv)} does not parse (exit {exc.code})")
        for argv in commands_of(b, NODE_COMMAND):
            names = [argv[k + 1].split(":=")[0] for k, word in enumerate(argv[:-1]) if word == "-p"]
            problems += [f"{b.name}: {NODE_COMMAND} has no parameter {n!r}"
                         for n in names if n not in node_params]
    with capsys.disabled():
        print(f"\n{len(RUN_BLOCKS)} shell blocks run by tests/test_readme.py; "
              f"{len(LISTED_BLOCKS)} not run:")
        for b in LISTED_BLOCKS:
            print(f"  {b.name}: {b.reason}")
    assert not problems, "\n".join(problems)


@pytest.mark.slow
@pytest.mark.parametrize("block", RUN_BLOCKS, ids=[b.name for b in RUN_BLOCKS])
def test_block_runs_on_a_fresh_clone(block: Block, tmp_path: Path) -> None:
    cwd = workdir(tmp_path)
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1", MPLBACKEND="Agg")
    res = subprocess.run(["bash", "-euo", "pipefail", "-c", block.text], cwd=cwd, env=env, text=True,
                         capture_output=True, timeout=BLOCK_TIMEOUT_S, check=False)
    report = f"{block.name} exit {res.returncode}\n--- block\n{block.text}--- stdout\n{res.stdout[-3000:]}" \
             f"--- stderr\n{res.stderr[-3000:]}"
    assert res.returncode == 0, report
    assert "Traceback" not in res.stderr, report
