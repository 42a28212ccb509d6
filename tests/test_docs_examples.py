"""Every code block of the README and the docs runs, and every output they show is compared, so the docs cannot rot.

The engine is Sybil: its Markdown lexer finds the fenced blocks (tests/docs_blocks.py), each block is a
region of a Sybil document and each page's blocks are evaluated in order, the Python ones in the document's
namespace. Our evaluators run the blocks (Python in this process, commands in one working directory) and
compare the output a page shows with the run's (tests/docs_output.py: numbers to the printed precision,
``varies`` fields for timings). One test per page; the blocks marked ``slow`` run only in the page's
``slow`` test (``--runslow``, which runs every block of the page in order), and the default test only parses
their ``reqiba`` commands with the real parser; each block marked ``skip`` is listed as a skipped test with
its reason. A block that the test runs changed (``sub``, ``args``: fewer episodes) cannot show its documented
output: ``--docs-as-written`` runs every block exactly as the page shows it (hours) and compares every
output. A failure names the file and line. The convention: docs/contributing_docs.md.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import subprocess
import sys
import traceback
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from docs_blocks import (
    INPUTS,
    ROOT,
    Block,
    Command,
    DocsBlockError,
    before_commands,
    command_argv,
    command_env,
    console_outputs,
    documented_pages,
    read_blocks,
    shell_commands,
)
from docs_output import output_mismatch
from sybil import Document, Example, Region

#: Pages not run yet, with the reason (listed as skipped tests).
PENDING: dict[str, str] = {}
#: Longest a command may run (s): past it the test fails instead of hanging.
COMMAND_TIMEOUT_S = 600

PAGES = documented_pages()
BLOCKS = {page: read_blocks(page) for page in PAGES}


def _rel(page: Path) -> str:
    return page.relative_to(ROOT).as_posix() if page.is_relative_to(ROOT) else str(page)


def _run_python(block: Block, namespace: dict[str, object], *, as_written: bool = False) -> str:
    """Run a python block in ``namespace``: what it printed on standard output."""
    # Leading newlines make the traceback's line numbers those of the Markdown file.
    code = compile("\n" * block.line + block.source(as_written=as_written), str(block.path), "exec")
    old_env = dict(os.environ)
    os.environ.update(block.env)
    out = io.StringIO()
    try:
        with contextlib.redirect_stdout(out):
            exec(code, namespace)
    except Exception:
        pytest.fail(
            f"{block.where}: the python block failed:\n{out.getvalue()[-2000:]}{traceback.format_exc(limit=-8)}",
            pytrace=False,
        )
    finally:
        os.environ.clear()
        os.environ.update(old_env)
    return out.getvalue()


def _run_reqiba(command: Command, env: dict[str, str]) -> tuple[int, str, str]:
    """A ``reqiba`` command run in this process through the console script's entry point (no new
    interpreter to start): its exit status, standard output and standard error."""
    from reqiba_sb3.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    old_env = dict(os.environ)
    os.environ.update(env)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                status = main(command.argv[1:])
            except SystemExit as exc:  # argparse's errors
                status = exc.code if isinstance(exc.code, int) else 1
    except Exception:
        return 1, out.getvalue(), err.getvalue() + traceback.format_exc(limit=-8)
    finally:
        os.environ.clear()
        os.environ.update(old_env)
    return status, out.getvalue(), err.getvalue()


def _run_commands(block: Block, commands: list[Command], cwd: Path) -> list[str]:
    """``reqiba`` commands run in this process, ``python`` ones in a subprocess, all in ``cwd``: what each
    printed on standard output (progress and warnings go to standard error)."""
    outputs = []
    for command in commands:
        where = f"{_rel(block.path)}:{command.line}"
        if command.argv[0] == "reqiba":
            status, stdout, stderr = _run_reqiba(command, {**block.env, **command.env})
            output = stdout + "\n" + stderr[-3000:]
        else:
            try:
                done = subprocess.run(
                    command_argv(command, sys.executable),
                    cwd=cwd,
                    env=command_env(block, command),
                    capture_output=True,
                    text=True,
                    timeout=COMMAND_TIMEOUT_S,
                    check=False,
                )
            except subprocess.TimeoutExpired:
                pytest.fail(f"{where}: {command.text!r} ran over {COMMAND_TIMEOUT_S} s", pytrace=False)
            status, stdout = done.returncode, done.stdout
            output = done.stdout[-1500:] + "\n" + done.stderr[-3000:]
        if status != 0:
            pytest.fail(f"{where}: {' '.join(command.argv)!r} exited with {status}:\n{output[-4000:]}", pytrace=False)
        outputs.append(stdout)
    return outputs


def _parse_commands(block: Block) -> None:
    """The ``reqiba`` commands of a block parsed by the real parser (no run): flags and values still exist."""
    from reqiba_sb3.cli.main import build_parser

    for command in shell_commands(block):
        if command.argv[0] != "reqiba":
            continue
        argv = command.argv[1:]
        try:
            build_parser(argv).parse_args(argv)
        except SystemExit:
            where = f"{_rel(block.path)}:{command.line}"
            pytest.fail(f"{where}: {command.text!r}: refused by the reqiba parser", pytrace=False)


def _run_page(
    page: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, *, with_slow: bool, as_written: bool = False
) -> None:
    if _rel(page) in PENDING:
        pytest.skip(f"{_rel(page)}: {PENDING[_rel(page)]}")
    blocks, errors = BLOCKS[page]
    if errors:
        pytest.fail("\n".join(errors), pytrace=False)
    tmp_path.mkdir(exist_ok=True)
    for name in INPUTS:
        (tmp_path / name).symlink_to(ROOT / name, target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    with _torch_threads_restored():
        _run_blocks(page, blocks, tmp_path, with_slow=with_slow or as_written, as_written=as_written)


@contextlib.contextmanager
def _torch_threads_restored() -> Iterator[None]:
    """Restore torch's thread count after a page: a page's python blocks run in this process, and one that
    calls ``torch.set_num_threads`` (the README does) must not change how later tests compute."""
    import torch

    threads = torch.get_num_threads()
    try:
        yield
    finally:
        torch.set_num_threads(threads)


#: Key of the document namespace set once a block of the page ran changed (``sub``, ``args``).
CHANGED = "__docs_changed__"
#: Mismatches of the page being run, with REQIBA_DOCS_ACTUAL_DIR set (reported together at its end).
MISMATCHES: list[str] = []
#: Key of the document namespace that holds what each block printed (block line -> outputs, or None: the
#: block ran changed, its documented output cannot be compared).
OUTPUTS = "__docs_outputs__"


def _compare(block: Block, documented: str, actual: str, where: str) -> None:
    diff = output_mismatch(documented, actual, block.varies)
    if diff is not None:
        message = (
            f"{where}: the output the page shows is not the run's (numbers compared to the printed precision; "
            f"fields that vary from run to run: the varies directive):\n{diff}"
        )
        actual_dir = os.environ.get("REQIBA_DOCS_ACTUAL_DIR")
        if not actual_dir:
            pytest.fail(message, pytrace=False)
        # for a writer refreshing the page: the run's output saved, the page goes on, the test fails at its end
        name = f"{_rel(block.path).replace('/', '_')}_{where.rsplit(':', 1)[1]}.txt"
        Path(actual_dir).mkdir(parents=True, exist_ok=True)
        (Path(actual_dir) / name).write_text(actual, encoding="utf-8")
        MISMATCHES.append(message)


def _code_evaluator(tmp_path: Path, *, with_slow: bool, as_written: bool) -> Callable[[Example], None]:
    """Sybil evaluator of a runnable block: runs it, keeps what it printed, compares a console block's output."""

    def evaluate(example: Example) -> None:
        block: Block = example.parsed
        outputs: dict[int, list[str] | None] = example.namespace.setdefault(OUTPUTS, {})
        if block.file and not block.skip:
            (tmp_path / block.file).parent.mkdir(parents=True, exist_ok=True)
            (tmp_path / block.file).write_text(block.source(as_written=as_written), encoding="utf-8")
        if block.runner is None or block.skip:
            return
        if block.slow and not with_slow:
            if block.runner != "python":
                _parse_commands(block)
            return
        # a block run changed makes the page's later outputs differ too (they may read what it made)
        if block.sized and not as_written:
            example.namespace[CHANGED] = True
        compared = as_written or not example.namespace.get(CHANGED, False)
        try:
            _run_commands(block, before_commands(block), tmp_path)
            if block.runner == "python":
                printed = [_run_python(block, example.namespace, as_written=as_written)]
            else:
                printed = _run_commands(block, shell_commands(block, as_written=as_written), tmp_path)
        except DocsBlockError as err:
            pytest.fail(str(err), pytrace=False)
        outputs[block.line] = printed if compared else None
        if block.runner == "console" and compared:
            commands = shell_commands(block, as_written=True)
            for command, documented, actual in zip(commands, console_outputs(block), printed, strict=True):
                if documented.strip():
                    _compare(block, documented, actual, f"{_rel(block.path)}:{command.line}")

    return evaluate


def _output_evaluator(example: Example) -> None:
    """Sybil evaluator of an output block: the output of the block before it, as that block printed it."""
    block: Block = example.parsed
    source = block.output_of
    assert source is not None
    printed = example.namespace.get(OUTPUTS, {}).get(source.line)
    if printed is None:  # not run here (slow, skipped) or run changed (sub, args): --docs-as-written compares it
        return
    _compare(block, block.code, "".join(printed), block.where)


def _run_blocks(page: Path, blocks: list[Block], tmp_path: Path, *, with_slow: bool, as_written: bool) -> None:
    """The page as a Sybil document: one region per block, evaluated in order in one namespace."""
    text = page.read_text(encoding="utf-8")
    document = Document(text, str(page))
    document.namespace["__name__"] = "__main__"
    starts = [0, *(i + 1 for i, c in enumerate(text) if c == "\n")]
    code = _code_evaluator(tmp_path, with_slow=with_slow, as_written=as_written)
    for block in blocks:
        start = starts[block.line - 1]
        evaluator = _output_evaluator if block.output_of is not None else code
        document.add(Region(start, start + 1, parsed=block, evaluator=evaluator))
    MISMATCHES.clear()
    for example in document:
        example.evaluate()
    if MISMATCHES:
        pytest.fail("\n".join(MISMATCHES), pytrace=False)


def _runnable(page: Path, *, slow: bool) -> bool:
    """Whether the page's default (or slow) test has anything to do: blocks to run, ``reqiba`` commands of
    slow blocks to parse (default test), or errors to report."""
    blocks, errors = BLOCKS[page]
    runs = [b for b in blocks if b.runner and not b.skip]
    if slow:
        return bool(errors) or any(b.slow for b in runs)
    parsed = [b for b in runs if b.slow and b.runner != "python" and re.search(r"^\W*reqiba ", b.code, re.M)]
    return bool(errors) or any(not b.slow for b in runs) or bool(parsed)


@pytest.mark.parametrize("page", [p for p in PAGES if _runnable(p, slow=False) or _rel(p) in PENDING], ids=_rel)
def test_page_code_runs(page: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _run_page(page, tmp_path, monkeypatch, with_slow=False)


@pytest.mark.slow
@pytest.mark.parametrize("page", [p for p in PAGES if _runnable(p, slow=True)], ids=_rel)
def test_page_code_runs_with_slow_blocks(page: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _run_page(page, tmp_path, monkeypatch, with_slow=True)


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    """``test_page_as_written`` exists only with ``--docs-as-written`` (one test per page that runs a block)."""
    if metafunc.function.__name__ == "test_page_as_written":
        wanted = metafunc.config.getoption("--docs-as-written")
        pages = [p for p in PAGES if _runnable(p, slow=True) or _runnable(p, slow=False)] if wanted else []
        metafunc.parametrize("page", pages, ids=_rel)


def test_page_as_written(page: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every block as the page shows it (no sub, no args; slow ones too) and every output compared."""
    _run_page(page, tmp_path, monkeypatch, with_slow=True, as_written=True)


NOT_RUN = [b for p in PAGES if _rel(p) not in PENDING for b in BLOCKS[p][0] if b.runner and b.skip]


@pytest.mark.parametrize("block", NOT_RUN, ids=lambda b: b.where)
def test_block_marked_not_runnable(block: Block) -> None:
    pytest.skip(f"{block.where}: not run: {block.skip}")


# ------------------------------------------------------------------------------------- the reader itself
def _blocks(tmp_path: Path, text: str) -> tuple[list[Block], list[str]]:
    page = tmp_path / "page.md"
    page.write_text(text)
    return read_blocks(page)


def test_directives_skip_slow_args_env_and_sub_are_read(tmp_path: Path) -> None:
    text = (
        "Intro\n\n<!-- docs-test: args --episodes 2; env A=1 B=x; slow -->\n```bash\n"
        "reqiba train --preset fast \\\n    --episodes 150  # a comment\nX=3 python -m a.b\n```\n\n"
        "<!-- docs-test: skip needs a Ray cluster -->\n```console\n$ reqiba sweep all\noutput\n```\n"
        "<!-- docs-test: sub 'n=3000' 'n=30'; before reqiba train --output 'm 1.zip' -->\n"
        "```python\nprint(n=3000)\n```\n"
    )
    (shell, skipped, python), errors = _blocks(tmp_path, text)
    assert errors == []
    assert (shell.line, shell.slow, shell.env, shell.args) == (4, True, {"A": "1", "B": "x"}, ("--episodes", "2"))
    commands = shell_commands(shell)
    assert [c.line for c in commands] == [5, 7]
    assert commands[0].argv == ["reqiba", "train", "--preset", "fast", "--episodes", "150", "--episodes", "2"]
    assert (commands[1].env, commands[1].argv) == ({"X": "3"}, ["python", "-m", "a.b", "--episodes", "2"])
    assert skipped.skip == "needs a Ray cluster" and [c.argv for c in shell_commands(skipped)] == [
        ["reqiba", "sweep", "all"]
    ]
    assert python.source() == "print(n=30)\n"
    assert [(c.line, c.argv) for c in before_commands(python)] == [(15, ["reqiba", "train", "--output", "m 1.zip"])]


def test_console_blocks_run_only_the_prompted_lines(tmp_path: Path) -> None:
    (block,), _ = _blocks(
        tmp_path, "```console\n$ python -c 'print(1)'\n1\n$ reqiba evaluate \\\n> --episodes 3\n```\n"
    )
    assert [c.argv for c in shell_commands(block)] == [
        ["python", "-c", "print(1)"],
        ["reqiba", "evaluate", "--episodes", "3"],
    ]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("```bash\nmake demo\n```\n", r"page.md:2: 'make demo' is not a reqiba or python command"),
        ("```bash\nreqiba train | tee log\n```\n", "pipes, redirections"),
    ],
)
def test_commands_that_cannot_run_must_be_marked(tmp_path: Path, text: str, message: str) -> None:
    (block,), errors = _blocks(tmp_path, text)
    assert errors == []
    with pytest.raises(DocsBlockError, match=message):
        shell_commands(block)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("```\n$ reqiba evaluate\n```\n", r"page.md:1: an untagged block that starts with '\$ reqiba evaluate'"),
        ("<!-- docs-test: skip -->\n```bash\nmake\n```\n", "skip needs a reason"),
        ("<!-- docs-test: fast -->\n```bash\nreqiba\n```\n", "directive 'fast' is invalid"),
        ("<!-- docs-test: args -n 2 -->\n```python\nx = 1\n```\n", "args applies to commands"),
        (
            "<!-- docs-test: slow -->\n```yaml\na: 1\n```\n",
            "a yaml block does not run: its docs-test directives can be",
        ),
        ("<!-- docs-test: file ../x.yml -->\n```yaml\na: 1\n```\n", "directive 'file ../x.yml' is invalid"),
    ],
)
def test_malformed_blocks_are_reported_with_their_line(tmp_path: Path, text: str, message: str) -> None:
    _, errors = _blocks(tmp_path, text)
    assert len(errors) == 1
    assert re.search(message, errors[0]), errors


def test_a_sub_that_does_not_match_fails(tmp_path: Path) -> None:
    (block,), _ = _blocks(tmp_path, "<!-- docs-test: sub 'abc' 'x' -->\n```python\nprint(1)\n```\n")
    with pytest.raises(DocsBlockError, match=r"page.md:2: docs-test sub 'abc': not in the block"):
        block.source()


def test_a_failing_block_names_its_markdown_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    page = tmp_path / "page.md"
    page.write_text("# T\n\n```python\nx = 1\nraise RuntimeError('boom')\n```\n")
    BLOCKS[page] = read_blocks(page)
    try:
        with pytest.raises(pytest.fail.Exception) as failed:
            _run_page(page, tmp_path / "w", monkeypatch, with_slow=False)
    finally:
        del BLOCKS[page]
    assert "page.md:3: the python block failed" in str(failed.value)
    assert f'File "{page}", line 5' in str(failed.value)


def test_slow_commands_are_still_parsed_and_files_written(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    page = tmp_path / "page.md"
    page.write_text(
        "<!-- docs-test: file conf/train.yml -->\n```yaml\nepisodes: 3\n```\n\n"
        "<!-- docs-test: slow -->\n```bash\nreqiba train --config conf/train.yml --no-such-flag 1\n```\n"
    )
    BLOCKS[page] = read_blocks(page)
    try:
        with pytest.raises(pytest.fail.Exception, match=r"page.md:8: .*refused by the reqiba parser"):
            _run_page(page, tmp_path / "w", monkeypatch, with_slow=False)
    finally:
        del BLOCKS[page]
    assert (tmp_path / "w" / "conf" / "train.yml").read_text() == "episodes: 3\n"


# ------------------------------------------------------------------------------------- the output rule
@pytest.mark.parametrize(
    ("documented", "actual", "varies", "same"),
    [
        ("ratio 0.656 of the optimum", "ratio 0.6557 of the optimum", (), True),  # the page's precision
        ("ipnn_only 853.4 / 7.98", "ipnn_only 853.2 / 8.12", (), False),  # a stale number
        ("| a  |  1.0 |\n|----|-----:|", "| a  | 12.0 |\n|----|------:|", (), False),
        ("| a  |  1.0 |\n|----|-----:|", "| a  |  1.0 |\n|----|------:|", (), True),  # wider dashes
        ("| x |   20 |", "| x |  100 |", (), False),
        ("sweep took 3285 s on 2 cores", "sweep took 85 s on 2 cores", (), False),
        ("sweep took 3285 s on 2 cores", "sweep took 85 s on 2 cores", (r"\d+ s\b",), True),  # marked timing
        ("sweep took 3285 s on 3 cores", "sweep took 85 s on 2 cores", (r"\d+ s\b",), False),
        ("first\n...\nlast 1.50", "first\nprogress\nmore\nlast 1.5", (), True),  # lines left out
        ("first\nlast", "first\nlast\nextra", (), False),
        ("seeds 2000000..2000019", "seeds 2000000..2000099", (), False),
        ("run reqiba_dqn_1", "run reqiba_dqn_2", (), False),
    ],
)
def test_outputs_match_to_the_printed_precision(documented: str, actual: str, varies: tuple, same: bool) -> None:
    from docs_output import output_mismatch

    mismatch = output_mismatch(documented, actual, varies)
    assert (mismatch is None) == same, mismatch
    if not same:
        assert "--- documented" in mismatch and "+++ this run" in mismatch


def test_a_stale_output_fails_with_its_line_and_the_diff(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    page = tmp_path / "page.md"
    page.write_text(
        "```python\nprint(f'{2 / 3:.3f} of the optimum in 0.5 s')\n```\n\nIt prints:\n\n"
        "<!-- docs-test: varies '[\\d.]+ s' -->\n```text\n0.667 of the optimum in 9.1 s\n```\n\n"
        "```console\n$ python -c 'print(1.25)'\n1.3\n```\n"
    )
    BLOCKS[page] = read_blocks(page)
    try:
        with pytest.raises(pytest.fail.Exception) as failed:
            _run_page(page, tmp_path / "w", monkeypatch, with_slow=False)
    finally:
        del BLOCKS[page]
    # the text block matched (its timing varies); the console output 1.3 is not the run's 1.25 at 1 decimal
    assert "page.md:13: the output the page shows is not the run's" in str(failed.value)
    assert "-1.3\n+1.25" in str(failed.value)


def test_a_changed_block_is_compared_only_as_written(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    page = tmp_path / "page.md"
    page.write_text("<!-- docs-test: sub 'n = 3' 'n = 2' -->\n```python\nn = 3\nprint(n)\n```\n\n```text\n3\n```\n")
    BLOCKS[page] = read_blocks(page)
    try:
        _run_page(page, tmp_path / "w", monkeypatch, with_slow=False)  # printed 2: not compared
        _run_page(page, tmp_path / "w2", monkeypatch, with_slow=False, as_written=True)  # printed 3: compared
        page.write_text(page.read_text().replace("```text\n3", "```text\n4"))
        BLOCKS[page] = read_blocks(page)
        with pytest.raises(pytest.fail.Exception, match="page.md:7: the output the page shows is not the run's"):
            _run_page(page, tmp_path / "w3", monkeypatch, with_slow=False, as_written=True)
    finally:
        del BLOCKS[page]


DURATION = re.compile(r"\d+(?:[.,]\d+)?\s*(?:-\s*\d+(?:[.,]\d+)?\s*)?(?:s|ms|min|minutes?|h|hours?|seconds?)\b")


@pytest.mark.parametrize(
    "block", [b for p in PAGES for b in BLOCKS[p][0] if b.slow and not b.skip], ids=lambda b: b.where
)
def test_a_slow_block_says_how_long_it_takes(block: Block) -> None:
    """The prose since the previous block (or the block's own comments) names a duration."""
    lines = block.path.read_text(encoding="utf-8").splitlines()
    blocks = BLOCKS[block.path][0]
    before = [b for b in blocks if b.line < block.line]
    start = 0 if not before else before[-1].line + before[-1].code.count("\n") + 1
    prose = "\n".join(lines[start : block.line - 1])
    comments = "\n".join(line for line in block.code.splitlines() if "#" in line)
    assert DURATION.search(prose) or DURATION.search(comments), (
        f"{block.where}: a slow block that does not say how long"
    )
