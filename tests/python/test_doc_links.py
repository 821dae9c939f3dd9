"""The repository's docs stand on their own.

* Every relative Markdown link ``[x](path)`` / ``[x](path#anchor)`` in README.md, CONTRIBUTING.md,
  docs/*.md and datasets/**/README.md resolves to a file of the repository, and an ``#anchor`` to a
  heading of that file (GitHub's slug rule: lower case, punctuation dropped, spaces to '-', a
  repeated heading gets -1, -2, ...).
* Every repository path cited in a comment (or docstring) of the sources under calib/, metrology/,
  synth/, core/, tools/, pybind/, bench/, tests/ and scripts/ — a token that starts with a top-level
  directory of the repository, then '/', and ends in a file extension, e.g. ``docs/design.md``,
  ``tests/cpp/core_conic_test.cc`` — exists, and a ``.md#anchor`` after it names a heading. A
  public header may be cited the short way, ``calib/board.h`` for
  ``calib/include/circlemetry/calib/board.h`` (docs/design.md#libraries).
* No file cites what lies outside the repository: the project brief (``DESIGN.md``, an
  ``algorithms.md`` other than docs/algorithms.md, the brief's reference notes) or ``../shared`` /
  ``/work/shared`` — except the real third-party datasets, which tests and benches read from
  ``../shared/datasets`` (data, not a citation).

Each failure lists the offending file:line.
"""

from __future__ import annotations

import ast
import io
import pathlib
import re
import tokenize
from collections.abc import Iterator

ROOT = pathlib.Path(__file__).resolve().parents[2]

# Never part of the repository: git's data, build trees, caches, outputs.
SKIP_DIRS = {".git", "out", "__pycache__", ".pytest_cache", ".mypy_cache"}


def skipped_dir(rel: pathlib.PurePath) -> bool:
    first = rel.parts[0]
    return (first.startswith("build") or first.startswith(".venv")
            or any(p in SKIP_DIRS for p in rel.parts))


def repo_files() -> Iterator[pathlib.Path]:
    for path in sorted(ROOT.rglob("*")):
        rel = path.relative_to(ROOT)
        if skipped_dir(rel) or not path.is_file():
            continue
        yield path


def read_text(path: pathlib.Path) -> str | None:
    try:
        data = path.read_bytes()
    except OSError:
        return None
    if b"\0" in data:
        return None  # binary (images, fuzz inputs)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return None


def rel(path: pathlib.Path) -> str:
    return path.relative_to(ROOT).as_posix()


# --- Markdown ------------------------------------------------------------------------------------

FENCE = re.compile(r"^\s*(```|~~~)")
HEADING = re.compile(r"^\s{0,3}(#{1,6})\s+(.*?)\s*#*\s*$")
LINK = re.compile(r"(?<!!)\[(?:[^\]\\]|\\.)*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
HTML_ANCHOR = re.compile(r"<a\s+(?:name|id)=\"([^\"]+)\"", re.IGNORECASE)


def markdown_lines(text: str) -> Iterator[tuple[int, str]]:
    """(line number, line) outside fenced code blocks, with inline code spans blanked."""
    in_fence = False
    for no, line in enumerate(text.splitlines(), 1):
        if FENCE.match(line):
            in_fence = not in_fence
            continue
        if in_fence:
            continue
        yield no, re.sub(r"(`+)(.+?)\1", lambda m: " " * len(m.group(0)), line)


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: the rendered text, lower case, without punctuation (letters,
    digits, '_', '-' and spaces are kept), spaces to '-'."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link's text stays
    text = re.sub(r"<[^>]+>", "", text).replace("`", "")
    return re.sub(r"[^\w\- ]", "", text.strip().lower()).replace(" ", "-")


def anchors(path: pathlib.Path) -> set[str]:
    text = read_text(path) or ""
    found: set[str] = set()
    seen: dict[str, int] = {}
    in_fence = False
    for line in text.splitlines():
        if FENCE.match(line):
            in_fence = not in_fence
            continue
        if in_fence:
            continue
        found.update(HTML_ANCHOR.findall(line))
        m = HEADING.match(line)
        if m:
            base = slug(m.group(2))
            n = seen.get(base, 0)
            seen[base] = n + 1
            found.add(base if n == 0 else f"{base}-{n}")
    return found


def markdown_docs() -> list[pathlib.Path]:
    docs = [ROOT / "README.md", ROOT / "CONTRIBUTING.md", *sorted((ROOT / "docs").glob("*.md")),
            *sorted((ROOT / "datasets").rglob("README.md"))]
    return [d for d in docs if d.is_file()]


def check_target(source: pathlib.Path, target: str, base_dir: pathlib.Path) -> str | None:
    """Why `target` (a path, optionally with #anchor, relative to base_dir) does not resolve."""
    path_part, _, anchor = target.partition("#")
    dest = (base_dir / path_part).resolve() if path_part else source
    try:
        dest.relative_to(ROOT)
    except ValueError:
        return f"{target}: outside the repository"
    if not dest.exists():
        return f"{target}: no such file"
    if anchor:
        if dest.is_dir() or dest.suffix.lower() != ".md":
            return f"{target}: an anchor into a file that is not Markdown"
        if anchor.lower() not in anchors(dest):
            return f"{target}: {rel(dest)} has no heading with anchor #{anchor}"
    return None


def test_markdown_links_resolve() -> None:
    docs = markdown_docs()
    assert ROOT / "docs" / "design.md" in docs and ROOT / "docs" / "algorithms.md" in docs
    bad: list[str] = []
    checked = 0
    for doc in docs:
        for no, line in markdown_lines(read_text(doc) or ""):
            for target in LINK.findall(line):
                if re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", target):
                    continue  # http:, https:, mailto:
                checked += 1
                why = check_target(doc, target, doc.parent)
                if why:
                    bad.append(f"{rel(doc)}:{no}: {why}")
    assert checked > 20, f"only {checked} relative links found: is the link pattern broken?"
    assert not bad, "broken Markdown links:\n" + "\n".join(bad)


# --- Paths cited in source comments --------------------------------------------------------------

SOURCE_DIRS = ["calib", "metrology", "synth", "core", "tools", "pybind", "bench", "tests", "scripts"]
C_LIKE = {".cc", ".h", ".hpp", ".cpp", ".c"}
HASH_COMMENTS = {".sh", ".cmake", ".txt", ".yaml", ".yml", ".toml"}


def c_comments(text: str) -> Iterator[tuple[int, str]]:
    """(line number, text) of every // and /* */ comment, skipping string and char literals."""
    i, n, line = 0, len(text), 1
    while i < n:
        c = text[i]
        if c == "\n":
            line += 1
            i += 1
        elif text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            yield line, text[i + 2:j]
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j
            for k, part in enumerate(text[i + 2:j].split("\n")):
                yield line + k, part
            line += text.count("\n", i, j)
            i = j + 2
        elif c == "R" and text.startswith('R"', i) and (i == 0 or not text[i - 1].isalnum()):
            m = re.compile(r'R"([^(\s]{0,16})\(').match(text, i)
            if not m:
                i += 1
                continue
            end = text.find(")" + m.group(1) + '"', m.end())
            end = n if end < 0 else end + len(m.group(1)) + 2
            line += text.count("\n", i, end)
            i = end
        elif c == '"':
            j = i + 1
            while j < n and text[j] != '"' and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            i = j + 1
        elif c == "'":
            m = re.compile(r"'(\\.[^']*|[^\\'\n])'").match(text, i)
            i = m.end() if m else i + 1  # else a digit separator (1'000)
        else:
            i += 1


def python_comments(text: str) -> Iterator[tuple[int, str]]:
    try:
        for tok in tokenize.generate_tokens(io.StringIO(text).readline):
            if tok.type == tokenize.COMMENT:
                yield tok.start[0], tok.string
    except (tokenize.TokenError, SyntaxError):
        pass
    try:
        tree = ast.parse(text)
    except SyntaxError:
        return
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                for k, part in enumerate(body[0].value.value.split("\n")):
                    yield body[0].lineno + k, part


def hash_comments(text: str) -> Iterator[tuple[int, str]]:
    for no, line in enumerate(text.splitlines(), 1):
        m = re.search(r"(?:^|\s)#(.*)$", line)
        if m:
            yield no, m.group(1)


def comments(path: pathlib.Path, text: str) -> Iterator[tuple[int, str]]:
    suffix = path.suffix.lower()
    if suffix in C_LIKE:
        yield from c_comments(text)
    elif suffix in {".py", ".pyi"}:
        yield from python_comments(text)
    elif suffix in HASH_COMMENTS or text.startswith("#!"):
        yield from hash_comments(text)


def top_level_dirs() -> list[str]:
    return sorted(p.name for p in ROOT.iterdir()
                  if p.is_dir() and not skipped_dir(pathlib.PurePath(p.name))
                  and not p.name.startswith("."))


def cited_path_pattern() -> re.Pattern[str]:
    tops = "|".join(re.escape(d) for d in top_level_dirs())
    return re.compile(rf"(?<![\w./-])((?:{tops})/[\w./+-]*\.[A-Za-z]\w*)(#[\w-]+)?")


def resolve_cited(path: str) -> pathlib.Path | None:
    full = ROOT / path
    if full.exists():
        return full
    # The short form of a public header: <subsystem>/x.h = <subsystem>/include/circlemetry/<subsystem>/x.h
    sub, _, rest = path.partition("/")
    short = ROOT / sub / "include" / "circlemetry" / sub / rest
    return short if short.exists() else None


def source_files() -> Iterator[pathlib.Path]:
    for d in SOURCE_DIRS:
        for path in sorted((ROOT / d).rglob("*")):
            if path.is_file() and not skipped_dir(path.relative_to(ROOT)):
                yield path


def test_paths_cited_in_source_comments_exist() -> None:
    pattern = cited_path_pattern()
    bad: list[str] = []
    checked = 0
    for path in source_files():
        text = read_text(path)
        if text is None:
            continue
        for no, comment in comments(path, text):
            for cited, anchor in pattern.findall(comment):
                checked += 1
                dest = resolve_cited(cited)
                if dest is None:
                    bad.append(f"{rel(path)}:{no}: {cited}: no such file in the repository")
                elif anchor and dest.suffix == ".md" and anchor[1:].lower() not in anchors(dest):
                    bad.append(f"{rel(path)}:{no}: {cited}{anchor}: {rel(dest)} has no heading "
                               f"with that anchor")
    assert checked > 50, f"only {checked} cited paths found: is the comment scanner broken?"
    assert not bad, "comments cite files that do not exist:\n" + "\n".join(bad)


# --- Nothing outside the tree --------------------------------------------------------------------

# The brief's documents by name: ours only as docs/<name>.md (or <name>.md inside docs/).
BRIEF_DOC = re.compile(r"(?<![\w-])((?:[\w.-]*/)*)(design|algorithms|mrcal|style)\.md\b",
                       re.IGNORECASE)
SHARED = re.compile(r"(?:\.\./|/work/)shared\b(/[\w.-]+)?")
# The brief's reference folder and the paper's file there.
REFERENCE = re.compile(r"shared/reference|0a893496840927ec|reference/scratch")


def citation_problems(path: pathlib.Path, text: str) -> Iterator[str]:
    in_docs = rel(path).startswith("docs/")
    for no, line in enumerate(text.splitlines(), 1):
        for m in BRIEF_DOC.finditer(line):
            prefix, name = m.group(1), m.group(2)
            ours = name.islower() and (prefix.endswith("docs/") or (in_docs and prefix in {"", "./"}))
            if not ours:
                yield (f"{rel(path)}:{no}: cites {m.group(0)!r}, a document outside the repository "
                       f"(cite docs/design.md or docs/algorithms.md)")
        for m in SHARED.finditer(line):
            if m.group(1) != "/datasets":
                yield f"{rel(path)}:{no}: cites {m.group(0)!r} outside the repository"
        for m in REFERENCE.finditer(line):
            yield f"{rel(path)}:{no}: cites the brief's reference material {m.group(0)!r}"


def test_nothing_cites_the_brief_or_shared_notes() -> None:
    this = pathlib.Path(__file__).resolve()
    bad: list[str] = []
    scanned = 0
    for path in repo_files():
        if path.resolve() == this:
            continue  # names the forbidden forms to forbid them
        text = read_text(path)
        if text is None:
            continue
        scanned += 1
        bad.extend(citation_problems(path, text))
    assert scanned > 100
    assert not bad, "citations of material outside the repository:\n" + "\n".join(bad)
