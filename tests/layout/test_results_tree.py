"""benchmarks/results holds the current reports, not an archive of runs (docs/results.md).

Two rules. The folder holds at most MAX_FILES files. Every `benchmarks/results/...` path that
README.md or a page under docs/ cites is in the tree, or its line names a commit that holds it:
superseded run files leave the tree and stay in git history, and the page says where.
"""

from __future__ import annotations

import fnmatch
import functools
import glob
import re
import subprocess
from collections.abc import Iterable
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "benchmarks" / "results"
DOCS = (ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md")))
MAX_FILES = 200

# A cited path: "benchmarks/results" and what follows it up to the first character a path of the
# folder cannot hold, with the relative prefix ("../", "../../") a Markdown link gives it.
CITED = re.compile(r"(?P<prefix>(?:\.\./)*)(?P<path>benchmarks/results(?:/[\w.*-]+)*/?)")
# A commit named on the line: "commit 084f025", "at commit 084f025", "git show 084f025:<path>",
# "git ls-tree -r --name-only 084f025 <path>".
COMMIT = re.compile(r"\b(?:commit|git show|git ls-tree(?: -r)?(?: --name-only)?) ([0-9a-f]{7,40})\b")


def citations(text: str) -> list[tuple[int, str, bool, list[str]]]:
    """(line number, cited path, whether it is a Markdown link target, commits named on the line).

    Left out: a path followed by `<` or `{` (a pattern such as `campaigns/<spec>/<cell>.json`,
    not a file) and a command's `--out` target (where a run writes, not what the page points at)."""
    found = []
    for number, line in enumerate(text.splitlines(), 1):
        commits = COMMIT.findall(line)
        for match in CITED.finditer(line):
            if line[match.end():match.end() + 1] in ("<", "{"):
                continue
            if re.search(r"--out[ =]$", line[:match.start()]):
                continue
            path = match["path"].rstrip(".")     # a sentence's full stop is not part of the path
            is_link = line[:match.start()].endswith("](")
            found.append((number, match["prefix"] + path if is_link else path, is_link, commits))
    return found


def matches(path: str, files: Iterable[str]) -> bool:
    """Some of `files` (paths under one root) is `path`, lies in the folder `path`, matches its glob,
    or is a report named by its stem (`pacc_calibration/score_range` for its `.json` and `.md`)."""
    folder, stem = path.rstrip("/") + "/", path + "."
    return any(f == path or f.startswith((folder, stem)) or fnmatch.fnmatchcase(f, path) for f in files)


def in_tree(doc: Path, cited: str, is_link: bool) -> bool:
    """The cited path exists: a link from the page's own folder, a plain mention from the
    repository root."""
    path = (doc.parent if is_link else ROOT) / cited
    return bool(glob.glob(str(path)) or glob.glob(str(path) + ".*"))


@functools.cache
def files_at(commit: str) -> tuple[str, ...]:
    """The files under benchmarks/results at `commit` (none when the commit is not in this clone)."""
    listed = subprocess.run(["git", "-C", str(ROOT), "ls-tree", "-r", "--name-only", commit, "--", "benchmarks/results"],
                            capture_output=True, text=True)
    return tuple(listed.stdout.split()) if listed.returncode == 0 else ()


def broken_citations(doc: Path, text: str) -> list[str]:
    """'page:line: path' for each cited path neither in the tree nor in a commit named on its line."""
    broken = []
    for number, cited, is_link, commits in citations(text):
        if in_tree(doc, cited, is_link):
            continue
        repo_path = ((doc.parent if is_link else ROOT) / cited).resolve().relative_to(ROOT).as_posix()
        if not any(matches(repo_path, files_at(commit)) for commit in commits):
            broken.append(f"{doc.relative_to(ROOT)}:{number}: {cited}")
    return broken


def test_results_folder_holds_at_most_max_files():
    files = [p for p in RESULTS.rglob("*") if p.is_file()]
    assert len(files) <= MAX_FILES, (
        f"benchmarks/results holds {len(files)} files (at most {MAX_FILES}): remove superseded runs with "
        "`git rm` and name the commit that holds them where a page cites them")


def test_every_cited_results_path_is_in_the_tree_or_in_a_named_commit():
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout: the commits that hold removed files cannot be read")
    broken = [b for doc in DOCS for b in broken_citations(doc, doc.read_text())]
    assert not broken, ("cited but neither in the tree nor in a commit named on the same line "
                        "(e.g. 'at commit <hash>' or `git show <hash>:<path>`):\n" + "\n".join(broken))


def test_a_removed_path_needs_a_commit_that_holds_it():
    """The check itself, on learning_log/, which left the tree in c15b1b9: a link to it fails alone,
    passes beside its last commit 084f025 and fails beside c15b1b9, which no longer holds it; a link
    resolves from the page's folder, and a pattern or an `--out` target is no citation."""
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout: the commits that hold removed files cannot be read")
    doc = ROOT / "docs" / "results.md"
    gone = "benchmarks/results/learning_log/learning.md"
    assert broken_citations(doc, f"[`learning_log/`](../{gone})") == [f"docs/results.md:1: ../{gone}"]
    assert broken_citations(doc, f"[`learning_log/`](../{gone}), at commit 084f025") == []
    assert broken_citations(doc, f"`{gone}` (`git show 084f025:{gone}`)") == []
    assert len(broken_citations(doc, f"[`learning_log/`](../{gone}), at commit c15b1b9")) == 1
    assert broken_citations(doc, "[policies](../benchmarks/results/policies.md)") == []
    assert len(broken_citations(doc, "[policies](benchmarks/results/policies.md)")) == 1   # docs/benchmarks/...
    assert len(broken_citations(doc, "[policies](../benchmarks/results/policy.md)")) == 1
    assert broken_citations(doc, "writes `benchmarks/results/campaigns/<spec>/<cell>.json`") == []
    assert broken_citations(doc, "python benchmarks/learning.py --out benchmarks/results/new_run") == []
