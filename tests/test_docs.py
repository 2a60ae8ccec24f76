"""The documentation, checked from its text: section citations and links resolve.

The code, the problem files and the docs cite the physics reference by section number
("docs/physics.md §6", "§10.3"). Every such number must be a heading of docs/physics.md,
and the headings must keep the numbering the citations were written against: sections 1 to
12 in order, the thesis's errors as 10.1 to 10.7. Relative links in the Markdown files must
name files that exist, and what docs/physics.md names in backticks (a file, a module's
function, an option or a file key) must exist in the code it points at.
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PHYSICS = ROOT / "docs" / "physics.md"
#: text files that may cite the reference; folders starting with "." (.venv, .git) and
#: results/ (generated) are not searched
SUFFIXES = (".py", ".md", ".toml")
SKIPPED = ("results",)

HEADING = re.compile(r"^#{2,3} (\d+(?:\.\d+)?)\.? \S", re.MULTILINE)
CITATION = re.compile(r"§(\d+(?:\.\d+)?)")
LINK = re.compile(r"\]\(([^)\s#]+)(?:#[^)]*)?\)")
CODE = re.compile(r"`([^`]+)`")
PACKAGES = ("models", "problems", "optimizer")


def text_files() -> list[Path]:
    found = []
    for path in sorted(ROOT.rglob("*")):
        parts = path.relative_to(ROOT).parts
        if any(p.startswith(".") for p in parts) or parts[0] in SKIPPED:
            continue
        if path.is_file() and path.suffix in SUFFIXES:
            found.append(path)
    return found


def section_numbers() -> list[str]:
    return HEADING.findall(PHYSICS.read_text(encoding="utf-8"))


def test_physics_sections_keep_their_numbering():
    numbers = section_numbers()
    top = [n for n in numbers if "." not in n]
    assert top == [str(k) for k in range(1, 13)]
    assert [n for n in numbers if n.startswith("10.")] == [f"10.{k}" for k in range(1, 8)]
    assert len(numbers) == len(set(numbers)), "a section number is used twice"
    # subsections follow their section
    for number in numbers:
        if "." in number:
            parent = number.split(".")[0]
            assert numbers.index(parent) < numbers.index(number)


def test_every_cited_section_is_a_heading():
    sections = set(section_numbers())
    cited: dict[str, list[str]] = {}
    for path in text_files():
        for number in CITATION.findall(path.read_text(encoding="utf-8")):
            cited.setdefault(number, []).append(str(path.relative_to(ROOT)))
    assert cited, "no citation of docs/physics.md by section found"
    missing = {number: sorted(set(files)) for number, files in cited.items() if number not in sections}
    assert not missing, f"cited sections that docs/physics.md does not have: {missing}"


def test_relative_links_in_markdown_resolve():
    broken = []
    for path in text_files():
        if path.suffix != ".md":
            continue
        for target in LINK.findall(path.read_text(encoding="utf-8")):
            if re.match(r"[a-z]+:", target):  # http:, https:, mailto:
                continue
            if not (path.parent / target).exists():
                broken.append(f"{path.relative_to(ROOT)} -> {target}")
    assert not broken, f"links to files that do not exist: {broken}"


def resolves(dotted: str) -> bool:
    """Whether ``models.x.name`` (a module, then attributes) names something that exists."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):  # the longest importable prefix, then attributes
        try:
            value = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        try:
            for attribute in parts[cut:]:
                value = getattr(value, attribute)
        except AttributeError:
            return False
        return True
    return False


def test_names_in_the_physics_reference_exist():
    """Files and folders by path, functions and classes by their dotted module path; every
    other name in backticks (a function, an option, a file key, a command) must occur as a
    word in the code or the format pages, so that a rename cannot leave the page behind."""
    pages = ("PROBLEM_FORMAT.md", "SOLUTION_SCHEMA.md")
    source = "\n".join(path.read_text(encoding="utf-8") for path in text_files()
                       if path.relative_to(ROOT).parts[0] in PACKAGES or path.name in pages)
    missing = []
    for name in sorted(set(CODE.findall(PHYSICS.read_text(encoding="utf-8")))):
        if "/" in name:
            found = (ROOT / name).exists()
        elif name.split(".")[0] in PACKAGES:
            found = resolves(name)
        else:
            word = re.sub(r"^\[[^]]*\] ", "", name).split(" = ")[0].split()[-1]
            found = re.search(rf"(?<![\w-]){re.escape(word)}(?![\w-])", source) is not None
        if not found:
            missing.append(name)
    assert not missing, f"docs/physics.md names what the code does not have: {missing}"


def test_no_citation_of_a_page_users_do_not_have():
    """The physics reference ships with the code, as docs/physics.md; nothing cites the
    project's private specification (its name in capitals, or its file), which users never see."""
    private = re.compile(r"\bSP" + r"EC(?:\.md)?\b")  # split, so that this line is no citation itself
    found = [f"{path.relative_to(ROOT)}:{k + 1}" for path in text_files()
             for k, line in enumerate(path.read_text(encoding="utf-8").splitlines()) if private.search(line)]
    assert not found, f"citations of a specification users do not have: {found}"
