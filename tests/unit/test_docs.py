"""docs/ is the reference the code cites: every "eq. N" and "§N" resolves to a heading there,
and README/docs name no file outside the repository."""
from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
CITING = [ROOT / "lyapgen", ROOT / "tests"]
# the shared documents the project started from live outside the repository
OUTSIDE = ("THEORY" + ".md", "SPEC" + ".md", "/work/" + "shared", "seed/" + "000_")

_RANGE = r"\d+(?:\s*[–-]\s*\d+)?"
EQ = re.compile(rf"\beq\.\s*({_RANGE}(?:\s*,\s*{_RANGE})*)")
SECTION = re.compile(rf"(?:(docs/[\w.-]+\.md)\s+)?§\s*({_RANGE})")


def _numbers(text: str) -> set:
    out = set()
    for item in re.split(r"\s*,\s*", text.strip()):
        bounds = [int(b) for b in re.split(r"\s*[–-]\s*", item) if b]
        lo, hi = bounds[0], bounds[-1]
        if hi < lo or hi - lo > 60:        # "eq. 13-1" style typos are not ranges
            hi = lo
        out.update(range(lo, hi + 1))
    return out


def _headings() -> dict:
    """docs file name -> its heading lines."""
    out = {}
    for md in sorted(DOCS.glob("*.md")):
        out[md.name] = [line for line in md.read_text(encoding="utf-8").splitlines()
                        if line.startswith("#")]
    return out


def _sources():
    for base in CITING:
        for path in sorted(base.rglob("*.py")):
            if "__pycache__" not in path.parts:
                yield path


def test_every_equation_cited_in_the_code_has_a_heading_in_docs():
    covered = set()
    for lines in _headings().values():
        for line in lines:
            for m in EQ.finditer(line):
                covered |= _numbers(m.group(1))
    missing = []
    for path in _sources():
        text = path.read_text(encoding="utf-8")
        for m in EQ.finditer(text):
            for n in sorted(_numbers(m.group(1)) - covered):
                line = text.count("\n", 0, m.start()) + 1
                missing.append(f"{path.relative_to(ROOT)}:{line}: eq. {n}")
    assert not missing, "cited but no docs/ heading covers them:\n" + "\n".join(missing)


def test_every_section_cited_in_the_code_has_a_heading_in_docs():
    headings = _headings()

    def sections(lines) -> set:
        out = set()
        for line in lines:
            for m in re.finditer(rf"§\s*({_RANGE})", line):
                out |= _numbers(m.group(1))
        return out
    by_file = {name: sections(lines) for name, lines in headings.items()}
    anywhere = set().union(*by_file.values())
    missing = []
    for path in _sources():
        text = path.read_text(encoding="utf-8")
        for m in SECTION.finditer(text):
            doc, nums = m.group(1), _numbers(m.group(2))
            if doc is not None:
                name = doc.split("/", 1)[1]
                have = by_file.get(name)
                bad = nums if have is None else nums - have
            else:
                bad = nums - anywhere
            line = text.count("\n", 0, m.start()) + 1
            missing += [f"{path.relative_to(ROOT)}:{line}: {doc or ''} §{n}" for n in sorted(bad)]
    assert not missing, "cited but no docs/ heading has them:\n" + "\n".join(missing)


def _markdown_files():
    return [ROOT / "README.md"] + sorted(DOCS.glob("*.md"))


def test_readme_and_docs_name_no_file_outside_the_repository():
    bad = []
    for md in _markdown_files():
        text = md.read_text(encoding="utf-8")
        for word in OUTSIDE:
            if word in text:
                bad.append(f"{md.relative_to(ROOT)} names {word}")
        # links: [text](target) must exist in the repository (web links aside)
        for target in re.findall(r"\]\(([^)\s]+)\)", text):
            if re.match(r"[a-z]+:", target) or target.startswith("#"):
                continue
            path = (md.parent / target.split("#", 1)[0]).resolve()
            if not path.exists() or not path.is_relative_to(ROOT):
                bad.append(f"{md.relative_to(ROOT)} links to {target}, which is not in the "
                           "repository")
        # paths in code spans: `lyapgen/plant/expr.py`, `examples/chain3.yaml`
        for span in re.findall(r"`([^`\n]+)`", text):
            for p in re.findall(r"(?<![\w/])((?:lyapgen|tests|examples|docs|benchmarks|templates"
                                r"|generated)/[\w./-]*)", span):
                if any(c in span for c in "<*") or p.endswith("/"):
                    continue
                if not (ROOT / p).exists():
                    bad.append(f"{md.relative_to(ROOT)} names {p}, which does not exist")
    assert not bad, "\n".join(bad)


def test_the_code_names_no_document_outside_the_repository():
    bad = []
    for base in (ROOT / "lyapgen", ROOT / "tests", ROOT / "benchmarks", ROOT / "templates",
                 ROOT / "examples", ROOT / "generated"):
        for path in sorted(base.rglob("*")):
            if not path.is_file() or "__pycache__" in path.parts or path.suffix in (".pyc", ".so"):
                continue
            try:
                text = path.read_text(encoding="utf-8")
            except (UnicodeDecodeError, OSError):
                continue
            for word in OUTSIDE:
                if word in text:
                    bad.append(f"{path.relative_to(ROOT)} names {word}")
            if path != Path(__file__).resolve() and re.search(r"\b(THEORY|SPEC)\b", text):
                bad.append(f"{path.relative_to(ROOT)} cites the shared THEORY/SPEC documents")
    assert not bad, "\n".join(bad)


def test_docs_cover_every_method_and_key():
    from lyapgen.plant.methods import METHODS
    theory = (DOCS / "theory.md").read_text(encoding="utf-8")
    keys = (DOCS / "plant-file.md").read_text(encoding="utf-8")
    for name, info in METHODS.items():
        assert f"`{name}`" in theory, f"docs/theory.md does not describe {name}"
        assert f"`{name}`" in keys, f"docs/plant-file.md does not list {name}"
        for key in info.keys + info.gains:
            assert _described(key, keys), f"docs/plant-file.md does not describe {name}'s {key}"
    from lyapgen.plant.loader import PARAM_KEYS, SIM_KEYS, TOP_KEYS
    for key in TOP_KEYS + SIM_KEYS + PARAM_KEYS:
        assert _described(key, keys), f"docs/plant-file.md does not describe the key {key}"


def _described(key: str, text: str) -> bool:
    """``key`` appears as a code span or as a YAML key (``key:``) in ``text``."""
    return f"`{key}`" in text or re.search(rf"(^|[\s{{]){re.escape(key)}:", text, re.M) is not None
