"""The product's text: the README is a user's manual of at most 500 lines, the measurements live in
docs/, and neither they, the shipped model's record nor the code (comments, --help texts, tests,
scripts) narrate the development; the model's record names no paths of the machine it was made
on. Plain Python: needs no build."""
import json
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))
MODEL_RECORDS = sorted((ROOT / "models").glob("*.json"))

MAX_README_LINES = 500

# Words and phrases of a development diary (case-insensitive).
HISTORY_PATTERNS = [
    r"\bsessions? \d",
    r"\bsession-\d",
    r"\bissues? #?\d",
    r"\bthe issue's\b",
    r"\bscratch\b",
    r"\bas before\b",
    r"\bround \d",
    r"\bpreviously\b",
    r"\bwe tried\b",
    r"\bthis change\b",
    r"\bnow also\b",
    r"\bnew:",
    r"\bSTATUS\.md\b",
]

# Paths of a particular machine (the model's record must say how it was made, not where): an
# absolute path anywhere in a string, e.g. "--data /home/x/runs".
MACHINE_PATHS = [r"(^|[\s=:,;(\"'])/\w+/"]


def product_texts():
    return [README] + DOCS + MODEL_RECORDS


def code_texts():
    """Sources, tests, scripts and build files (their comments, --help texts and messages)."""
    files = [ROOT / "Makefile", ROOT / "CMakeLists.txt", ROOT / ".ci" / "run"]
    for top in ("src", "apps", "python", "scripts", "bench"):
        for path in sorted((ROOT / top).rglob("*")):
            if (path.is_file() and "__pycache__" not in path.parts and path.name != pathlib.Path(__file__).name
                    and (path.suffix in (".cc", ".h", ".py", ".sh", ".in", ".txt") or path.name == "CMakeLists.txt")):
                files.append(path)
    return files


def strip_code(markdown):
    """The text without fenced code blocks and inline code spans (links are not in code)."""
    markdown = re.sub(r"^```.*?^```", "", markdown, flags=re.S | re.M)
    return re.sub(r"`[^`\n]*`", "", markdown)


def github_anchor(heading):
    """The anchor GitHub gives a Markdown heading."""
    text = re.sub(r"`", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(markdown_file):
    text = re.sub(r"^```.*?^```", "", markdown_file.read_text(encoding="utf-8"), flags=re.S | re.M)
    return {github_anchor(m.group(1)) for m in re.finditer(r"^#{1,6}\s+(.*)$", text, flags=re.M)}


def relative_links(markdown_file):
    """(target path, anchor) of every relative link and image in a Markdown file."""
    text = strip_code(markdown_file.read_text(encoding="utf-8"))
    targets = re.findall(r"\]\(([^)\s]+)\)", text) + re.findall(r"<img[^>]*\ssrc=\"([^\"]+)\"", text)
    for target in targets:
        if re.match(r"^[a-z][a-z0-9+.-]*:", target):  # http:, https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        yield path, anchor


def test_readme_is_at_most_500_lines():
    n = len(README.read_text(encoding="utf-8").splitlines())
    assert n <= MAX_README_LINES, f"README.md has {n} lines (at most {MAX_README_LINES}): move details to docs/"


def test_the_measurement_documents_exist():
    names = {p.name for p in DOCS}
    assert {"results.md", "whvsnet.md", "robustness.md"} <= names, names
    assert not (ROOT / "src" / "whvs" / "model" / "STATUS.md").exists(), "the lab notebook lives in docs/whvsnet.md"


@pytest.mark.parametrize("path", product_texts() + code_texts(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_development_history(path):
    text = path.read_text(encoding="utf-8")
    found = []
    for pattern in HISTORY_PATTERNS:
        for m in re.finditer(pattern, text, flags=re.I):
            line = text.count("\n", 0, m.start()) + 1
            found.append(f"{path.name}:{line}: {m.group(0)!r}")
    assert not found, "development history in the product text:\n" + "\n".join(found)


@pytest.mark.parametrize("path", MODEL_RECORDS, ids=lambda p: str(p.relative_to(ROOT)))
def test_model_records_name_no_machine_paths(path):
    text = path.read_text(encoding="utf-8")
    record = json.loads(text)  # valid JSON

    def strings(x):
        if isinstance(x, dict):
            for v in x.values():
                yield from strings(v)
        elif isinstance(x, list):
            for v in x:
                yield from strings(v)
        elif isinstance(x, str):
            yield x

    bad = [s for s in strings(record) if s.startswith("/") or any(re.search(p, s) for p in MACHINE_PATHS)]
    assert not bad, f"{path.name} names paths of a machine: {bad}"
    # The loader checks the weights against these: they must stay.
    assert isinstance(record.get("md5"), str) and len(record["md5"]) == 32
    assert isinstance(record.get("bytes"), int) and record["bytes"] > 0


def test_readme_links_point_to_files_in_the_repository():
    missing = []
    for path, anchor in relative_links(README):
        target = (README.parent / path).resolve() if path else README
        if not target.exists():
            missing.append(path)
        elif anchor and target.suffix == ".md" and anchor not in anchors(target):
            missing.append(f"{path}#{anchor}")
    assert not missing, f"README.md links to what does not exist: {missing}"


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_docs_links_point_to_files_in_the_repository(doc):
    missing = []
    for path, anchor in relative_links(doc):
        target = (doc.parent / path).resolve() if path else doc
        if not target.exists():
            missing.append(path)
        elif anchor and target.suffix == ".md" and anchor not in anchors(target):
            missing.append(f"{path}#{anchor}")
    assert not missing, f"{doc.name} links to what does not exist: {missing}"


def test_readme_keeps_the_two_commands_and_the_robustness_page():
    text = README.read_text(encoding="utf-8")
    assert "make demo" in text and "make test" in text
    assert "docs/robustness.md" in text
