"""The code blocks of the README and the docs, read and run by tests/test_docs_examples.py.

The convention (what a page's author writes; also in docs/contributing_docs.md):

- `````python`` blocks run, those of one page in order in one namespace (``__name__ == "__main__"``), in a
  fresh working directory.
- `````bash`` / ``sh`` / ``shell`` blocks: every line is a command (``\\`` continues it, ``#`` starts a comment);
  `````console`` blocks: the lines after ``$ `` are commands, the others are output. Each command must be a
  ``reqiba ...`` or ``python ...`` command (leading ``NAME=value`` assignments allowed), and runs in the same
  working directory as the page's Python blocks, with the repository's ``zoo_configs/``, ``bench/`` and
  ``docs/`` (the committed results) linked into it: ``reqiba`` in the test's process through the console
  script's entry point (``reqiba_sb3.cli.main.main``), ``python`` in a new interpreter.
- Other blocks (``text``, ``yaml``, untagged, ...) do not run; an untagged block that starts like a command
  or like Python (``$ ``, ``reqiba ``, ``python ``, ``import ``, ``from ``) is refused: tag it.
- An HTML comment on the line before a block changes how it runs, one or more directives separated by ``;``::

    <!-- docs-test: skip needs a Ray cluster and hours -->   not run; the reason is required and listed
    <!-- docs-test: slow -->                                 run only with --runslow
    <!-- docs-test: args --episodes 2 --eval-episodes 2 -->  appended to every command of the block
    <!-- docs-test: env REQIBA_X=1 -->                       environment of the block
    <!-- docs-test: sub 'total_timesteps=3000' 'total_timesteps=300' -->
                                                             replace text before running (it must occur)
    <!-- docs-test: before reqiba train --episodes 2 --output models/m.zip -->
                                                             a command run first (a file the block needs)
    <!-- docs-test: file train.yml -->                       (any block) its text is written to that file
                                                             in the working directory, for the next blocks

  ``args`` comes last on the command line, so it overrides the documented flag (argparse keeps the last).
"""

from __future__ import annotations

import dataclasses
import os
import re
import shlex
from pathlib import Path

from sybil import Document, Region
from sybil.parsers.markdown.lexers import FencedCodeBlockLexer

ROOT = Path(__file__).resolve().parents[1]
#: fence language -> how it runs
RUNNERS = {"python": "python", "py": "python", "bash": "shell", "sh": "shell", "shell": "shell", "console": "console"}
#: Repository folders linked into the working directory of a page's commands (inputs, never written).
INPUTS = ("zoo_configs", "bench", "docs")
#: The programs a documented command may start.
PROGRAMS = ("reqiba", "python", "python3")
DIRECTIVE = re.compile(r"^\s*<!--\s*docs-test:(.*?)-->\s*$")
#: Languages of a block that can show the output of the runnable block before it.
OUTPUT_LANGS = ("", "text", "console", "output")
LOOKS_RUNNABLE = ("$ ", "reqiba ", "python ", "import ", "from ")


class DocsBlockError(ValueError):
    """A block the runner cannot read or run, with its file and line."""


@dataclasses.dataclass
class Block:
    """One fenced code block and its ``docs-test`` directives."""

    path: Path
    line: int  #: line of the opening fence (1-based)
    lang: str
    code: str
    skip: str | None = None
    slow: bool = False
    args: tuple[str, ...] = ()
    env: dict[str, str] = dataclasses.field(default_factory=dict)
    subs: tuple[tuple[str, str], ...] = ()
    before: tuple[str, ...] = ()  #: commands run before the block
    file: str | None = None  #: the block's text is saved under this name in the working directory
    varies: tuple[str, ...] = ()  #: regular expressions of output fields that differ from run to run (timings)
    not_output: str | None = None  #: why a text block after a runnable block is not its output
    output_of: Block | None = dataclasses.field(default=None, repr=False)  #: the block whose output this shows

    @property
    def where(self) -> str:
        return f"{self.path.relative_to(ROOT).as_posix() if self.path.is_relative_to(ROOT) else self.path}:{self.line}"

    @property
    def runner(self) -> str | None:
        return RUNNERS.get(self.lang)

    @property
    def sized(self) -> bool:
        """Whether the test runs the block changed (``sub``, ``args``): then its output is not the documented one."""
        return bool(self.subs or self.args)

    def source(self, *, as_written: bool = False) -> str:
        """The code with the ``sub`` directives applied (``as_written``: as the page shows it)."""
        code = self.code
        for old, new in () if as_written else self.subs:
            if old not in code:
                raise DocsBlockError(f"{self.where}: docs-test sub {old!r}: not in the block")
            code = code.replace(old, new)
        return code


@dataclasses.dataclass
class Command:
    """One command of a shell or console block."""

    line: int
    argv: list[str]
    env: dict[str, str]
    text: str


def _compiles(pattern: str) -> bool:
    try:
        re.compile(pattern)
    except re.error:
        return False
    return True


def _apply_directives(block: Block, text: str) -> None:
    for directive in filter(None, (d.strip() for d in text.split(";"))):
        name, _, rest = directive.partition(" ")
        words = [] if name in ("skip", "not-output") else shlex.split(rest)
        if name == "skip":
            if not rest.strip():
                raise DocsBlockError(f"{block.where}: docs-test skip needs a reason")
            block.skip = rest.strip()
        elif name == "slow" and not words:
            block.slow = True
        elif name == "args" and words:
            block.args += tuple(words)
        elif name == "env" and words and all("=" in w for w in words):
            block.env.update(w.split("=", 1) for w in words)
        elif name == "sub" and len(words) == 2:
            block.subs += ((words[0], words[1]),)
        elif name == "before" and words:
            block.before += (rest.strip(),)
        elif name == "file" and len(words) == 1 and not Path(words[0]).is_absolute() and ".." not in words[0]:
            block.file = words[0]
        elif name == "varies" and words and all(_compiles(w) for w in words):
            block.varies += tuple(words)
        elif name == "not-output" and rest.strip():
            block.not_output = rest.strip()
        else:
            raise DocsBlockError(
                f"{block.where}: docs-test directive {directive!r} is invalid: allowed skip REASON, slow, "
                "args ARG..., env NAME=VALUE..., sub OLD NEW, before COMMAND, file NAME (relative), "
                "varies REGEX..., not-output REASON"
            )
    if block.args and block.runner == "python":
        raise DocsBlockError(f"{block.where}: docs-test args applies to commands, not to a python block: use sub")


def _fenced_blocks(path: Path, text: str) -> list[tuple[int, str, str]]:
    """(line of the opening fence, language, body) of every top-level fenced block, lexed by Sybil's Markdown
    lexer (backtick and tilde fences, indented fences in lists, nested fences); a fence inside another block
    (an example of the convention in a ``~~~text`` block) belongs to that block."""
    document = Document(text, str(path))
    regions = sorted(FencedCodeBlockLexer(language=r"[\w+-]*")(document), key=lambda r: (r.start, -r.end))
    top: list[Region] = []
    for region in regions:
        if top and region.end <= top[-1].end:
            continue  # nested in the previous top-level block
        top.append(region)
    return [(text.count("\n", 0, r.start) + 1, r.lexemes["language"].lower(), str(r.lexemes["source"])) for r in top]


def read_blocks(path: Path) -> tuple[list[Block], list[str]]:
    """The fenced code blocks of a Markdown file, and the errors found reading them."""
    text = path.read_text(encoding="utf-8")
    lines = text.splitlines()
    blocks: list[Block] = []
    errors: list[str] = []
    previous: Block | None = None
    for line, lang, source in _fenced_blocks(path, text):
        body = source.splitlines()
        block = Block(path=path, line=line, lang=lang, code="\n".join(body) + "\n")
        j = line - 2
        while j >= 0 and not lines[j].strip():
            j -= 1
        try:
            directive = DIRECTIVE.match(lines[j]) if j >= 0 else None
            if directive:
                _apply_directives(block, directive.group(1))
            first = next((b.strip() for b in body if b.strip()), "")
            if not lang and first.startswith(LOOKS_RUNNABLE):
                raise DocsBlockError(
                    f"{block.where}: an untagged block that starts with {first[:30]!r}: tag it "
                    "python, bash or console (it runs) or text (it does not)"
                )
            if directive and block.runner is None and not _only_output_directives(block):
                raise DocsBlockError(
                    f"{block.where}: a {lang or 'untagged'} block does not run: its docs-test directives can be "
                    "file, varies or not-output"
                )
        except (DocsBlockError, ValueError) as err:
            errors.append(str(err) if isinstance(err, DocsBlockError) else f"{block.where}: {err}")
        if block.runner is None and lang in OUTPUT_LANGS and previous is not None and previous.runner:
            if block.not_output is None and block.file is None:
                block.output_of = previous
        blocks.append(block)
        previous = block
    return blocks, errors


def _only_output_directives(block: Block) -> bool:
    return not (block.skip or block.slow or block.args or block.env or block.subs or block.before)


def _logical_lines(block: Block, code: str, outputs: list[list[str]] | None = None) -> list[tuple[int, str]]:
    """(line number, command text) of a shell or console block, continuations joined; ``outputs`` receives the
    lines a console block shows after each command (its output)."""
    commands: list[tuple[int, str]] = []
    pending: tuple[int, str] | None = None
    for offset, raw in enumerate(code.splitlines(), start=block.line + 1):
        line = raw.rstrip()
        if pending is None:
            if block.runner == "console":
                if not line.startswith("$ "):
                    if outputs is not None and commands:
                        outputs[len(commands) - 1].append(line)
                    continue  # output
                if outputs is not None:
                    outputs.append([])
                line = line[2:]
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            pending = (offset, "")
        elif block.runner == "console" and line.startswith("> "):
            line = line[2:]
        text = pending[1] + line.rstrip("\\") + " "
        pending = (pending[0], text)
        if not line.endswith("\\"):
            commands.append((pending[0], pending[1].strip()))
            pending = None
    if pending is not None:
        raise DocsBlockError(f"{block.where}: the command of line {pending[0]} ends with a continuation")
    return commands


def _command(block: Block, line: int, text: str, args: tuple[str, ...]) -> Command:
    where = f"{block.where.rsplit(':', 1)[0]}:{line}"
    try:
        words = shlex.split(text, comments=True)
    except ValueError as err:
        raise DocsBlockError(f"{where}: {err} in {text!r}") from None
    env = {}
    while words and re.match(r"^[A-Za-z_]\w*=", words[0]):
        name, _, value = words.pop(0).partition("=")
        env[name] = value
    if not words or words[0] not in PROGRAMS:
        raise DocsBlockError(
            f"{where}: {text!r} is not a reqiba or python command: size it or mark the block "
            "<!-- docs-test: skip REASON -->"
        )
    if any(w in ("|", ">", ">>", "<", "&&", "||", ";", "&") for w in words):
        raise DocsBlockError(f"{where}: {text!r}: pipes, redirections and command lists do not run here")
    return Command(line=line, argv=[*words, *args], env=env, text=text)


def before_commands(block: Block) -> list[Command]:
    """The block's ``before`` commands (no ``args`` appended)."""
    return [_command(block, block.line - 1, text, ()) for text in block.before]


def shell_commands(block: Block, *, as_written: bool = False) -> list[Command]:
    """The commands of a shell or console block, with the block's ``args`` appended (``as_written``: as the
    page shows them).

    :raises DocsBlockError: a command that is not ``reqiba``/``python`` (mark the block ``skip``), or a
        pipe/redirection the runner does not run.
    """
    args = () if as_written else block.args
    return [_command(block, n, text, args) for n, text in _logical_lines(block, block.source(as_written=as_written))]


def console_outputs(block: Block) -> list[str]:
    """The output a console block shows after each of its commands (one text per command, maybe empty)."""
    outputs: list[list[str]] = []
    _logical_lines(block, block.code, outputs)
    return ["\n".join(lines).strip("\n") for lines in outputs]


def documented_pages() -> list[Path]:
    """The Markdown files whose blocks run: the repository's top-level *.md and docs/**/*.md."""
    docs = [p for p in (ROOT / "docs").rglob("*.md") if "_hooks" not in p.parts]
    return sorted([*ROOT.glob("*.md"), *docs])


def command_argv(command: Command, python: str) -> list[str]:
    """The argv of a ``python ...`` command run with the interpreter ``python``."""
    if command.argv[0] == "reqiba":
        raise ValueError("reqiba commands run in the test's process (reqiba_sb3.cli.main.main), not as a subprocess")
    return [python, *command.argv[1:]]


def command_env(block: Block, command: Command) -> dict[str, str]:
    """The environment of a command: ours, the repository first on the path, the block's and the command's."""
    path = os.pathsep.join(filter(None, (str(ROOT), os.environ.get("PYTHONPATH"))))
    return {**os.environ, "PYTHONPATH": path, "MPLBACKEND": "Agg", **block.env, **command.env}
