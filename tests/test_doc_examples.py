"""The command-line examples of the README and docs/cli.md run as written, each from a fresh shell.

A page marks the blocks that are runnable here with ``<!-- examples: run by tests/test_doc_examples.py -->``
on the line before a ```sh block. Every command of such a block runs in a new ``bash`` with a minimal
environment and ``. ros2_ws/env.sh`` sourced first (what the README tells a new shell to do), in a
directory laid out as a clone: ``bags/`` (the committed samples), writing into ``out/``. Examples that
need ros2cli (``ros2 launch``, ``ros2 run``) or DDS stay outside the marked blocks; tests/test_launch.py
checks the launch examples.
"""
import os
import pathlib
import re
import shlex
import subprocess

import pytest

from grstab.cli import SUBCOMMAND_MODULES

ROOT = pathlib.Path(__file__).resolve().parents[1]
PAGES = ("README.md", "docs/cli.md")
MARKER = "<!-- examples: run by tests/test_doc_examples.py -->"
MARKED_BLOCK = re.compile(re.escape(MARKER) + r"\n```sh\n(.*?)^```", re.S | re.M)
SECONDS_PER_EXAMPLE = 300  # a bound against a hang, not a performance assert


def examples_in(text: str, page: str) -> list[tuple[str, str]]:
    """(``page:line``, command) of every command in the marked blocks of ``text``: continuation
    lines joined, blank and comment-only lines left out."""
    examples = []
    for block in MARKED_BLOCK.finditer(text):
        first_line = text.count("\n", 0, block.start(1)) + 1
        command, start = "", None
        for number, line in enumerate(block.group(1).splitlines(), first_line):
            if not command and (not line.strip() or line.lstrip().startswith("#")):
                continue
            start = start or number
            command += line[:-1] + " " if line.endswith("\\") else line
            if not line.endswith("\\"):
                examples.append((f"{page}:{start}", command))
                command, start = "", None
    return examples


def marked_examples(page: str) -> list[tuple[str, str]]:
    return examples_in((ROOT / page).read_text(encoding="utf-8"), page)


def all_examples() -> list[tuple[str, str]]:
    """Every marked example of the pages, each distinct command once (the first place it is given),
    in page order: a later one may read what an earlier one wrote."""
    seen, examples = set(), []
    for page in PAGES:
        for where, command in marked_examples(page):
            words = tuple(shlex.split(command, comments=True))  # the same command, whatever its comment
            if words not in seen:
                seen.add(words)
                examples.append((where, command))
    return examples


def test_the_reader_finds_the_marked_blocks():
    """Only marked blocks count; a continued line is one command, comments are no command."""
    text = ("```sh\nnot marked\n```\n" + MARKER + "\n```sh\n# a comment\n\na --x \\\n    --y  # why\nb\n```\n"
            "```sh\nnot marked either\n```\n")
    assert examples_in(text, "page") == [("page:8", "a --x      --y  # why"), ("page:10", "b")]
    for page in PAGES:
        assert marked_examples(page), f"{page} has no block marked {MARKER!r}"


def test_every_subcommand_has_a_runnable_example():
    """docs/cli.md gives one example of each subcommand (`grstab --help`) in its marked block."""
    used = {command.split()[1] for _, command in marked_examples("docs/cli.md")
            if command.startswith("grstab ")}
    subcommands = {name.replace("_", "-") for name in SUBCOMMAND_MODULES}
    assert subcommands - used == set(), f"docs/cli.md has no runnable example of {sorted(subcommands - used)}"


@pytest.fixture(scope="module")
def clone(tmp_path_factory):
    """A directory laid out as a clone for the examples: the committed bags, nothing else."""
    directory = tmp_path_factory.mktemp("clone")
    (directory / "bags").symlink_to(ROOT / "bags", target_is_directory=True)
    return directory


def fresh_shell_env(home: pathlib.Path) -> dict[str, str]:
    """What a new login shell has before `. ros2_ws/env.sh`: no venv, no ROS, no PYTHONPATH."""
    return {"HOME": str(home), "PATH": "/usr/local/bin:/usr/bin:/bin", "LANG": os.environ.get("LANG", "C.UTF-8")}


@pytest.mark.slow
@pytest.mark.parametrize("where, command", all_examples(), ids=[where for where, _ in all_examples()])
def test_example_runs_as_written(clone, where, command):
    script = f". {ROOT / 'ros2_ws' / 'env.sh'} && cd {clone} && {command}"
    result = subprocess.run(["bash", "-c", script], env=fresh_shell_env(clone), capture_output=True, text=True,
                            timeout=SECONDS_PER_EXAMPLE)
    assert result.returncode == 0, (f"{where}: `{command}` exited {result.returncode}\n"
                                    f"{result.stdout[-2000:]}\n{result.stderr[-2000:]}")
