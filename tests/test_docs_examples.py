"""Every code block of the README and the docs runs, so the docs cannot rot.

One test per page runs its blocks in order (Python blocks in one namespace, commands in one working
directory); the blocks marked ``slow`` run only in the page's ``slow`` test (``--runslow``, which runs every
block of the page in order), and the default test only parses their ``reqiba`` commands with the real
parser; each block marked ``skip`` is listed as a skipped test with its reason. A
failure names the file and line. The convention: tests/docs_blocks.py and docs/contributing_docs.md.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import subprocess
import sys
import traceback
from collections.abc import Iterator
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
    documented_pages,
    read_blocks,
    shell_commands,
)

#: Pages not run yet, with the reason (listed as skipped tests).
PENDING: dict[str, str] = {}
#: Longest a command may run (s): past it the test fails instead of hanging.
COMMAND_TIMEOUT_S = 600

PAGES = documented_pages()
BLOCKS = {page: read_blocks(page) for page in PAGES}


def _rel(page: Path) -> str:
    return page.relative_to(ROOT).as_posix() if page.is_relative_to(ROOT) else str(page)


def _run_python(block: Block, namespace: dict[str, object]) -> None:
    # Leading newlines make the traceback's line numbers those of the Markdown file.
    code = compile("\n" * block.line + block.source(), str(block.path), "exec")
    old_env = dict(os.environ)
    os.environ.update(block.env)
    try:
        exec(code, namespace)
    except Exception:
        pytest.fail(f"{block.where}: the python block failed:\n{traceback.format_exc(limit=-8)}", pytrace=False)
    finally:
        os.environ.clear()
        os.environ.update(old_env)


def _run_reqiba(command: Command, env: dict[str, str]) -> tuple[int, str]:
    """A ``reqiba`` command run in this process through the console script's entry point (no new
    interpreter to start): its exit status and output."""
    from reqiba_sb3.cli.main import main

    out = io.StringIO()
    old_env = dict(os.environ)
    os.environ.update(env)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
            try:
                status = main(command.argv[1:])
            except SystemExit as err:  # argparse's errors
                status = err.code if isinstance(err.code, int) else 1
    except Exception:
        return 1, out.getvalue() + traceback.format_exc(limit=-8)
    finally:
        os.environ.clear()
        os.environ.update(old_env)
    return status, out.getvalue()


def _run_commands(block: Block, commands: list[Command], cwd: Path) -> None:
    """``reqiba`` commands run in this process, ``python`` ones in a subprocess, all in ``cwd``."""
    for command in commands:
        where = f"{_rel(block.path)}:{command.line}"
        if command.argv[0] == "reqiba":
            status, output = _run_reqiba(command, {**block.env, **command.env})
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
            status, output = done.returncode, done.stdout[-1500:] + "\n" + done.stderr[-3000:]
        if status != 0:
            pytest.fail(f"{where}: {' '.join(command.argv)!r} exited with {status}:\n{output[-4000:]}", pytrace=False)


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


def _run_page(page: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, *, with_slow: bool) -> None:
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
        _run_blocks(blocks, tmp_path, with_slow=with_slow)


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


def _run_blocks(blocks: list[Block], tmp_path: Path, *, with_slow: bool) -> None:
    namespace: dict[str, object] = {"__name__": "__main__"}
    for block in blocks:
        if block.file and not block.skip:
            (tmp_path / block.file).parent.mkdir(parents=True, exist_ok=True)
            (tmp_path / block.file).write_text(block.source(), encoding="utf-8")
        if block.runner is None or block.skip:
            continue
        if block.slow and not with_slow:
            if block.runner != "python":
                _parse_commands(block)
            continue
        try:
            _run_commands(block, before_commands(block), tmp_path)
            if block.runner == "python":
                _run_python(block, namespace)
            else:
                _run_commands(block, shell_commands(block), tmp_path)
        except DocsBlockError as err:
            pytest.fail(str(err), pytrace=False)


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
        ("<!-- docs-test: slow -->\n```yaml\na: 1\n```\n", "a yaml block does not run: its only docs-test"),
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
