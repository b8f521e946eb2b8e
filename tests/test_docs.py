"""The documentation's links, its images and its sources: all inside the repository, each image once."""

import hashlib
import re
from urllib.parse import unquote

from tests.support.paths import ROOT

#: What the repository's own files are in, not the tree's build and tool output.
NOT_OURS = {".git", ".venv", "build", "__pycache__", ".pytest_cache", ".hypothesis", ".mypy_cache", ".ruff_cache"}
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
#: A Markdown link or image: [text](target) or ![alt](target).
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
#: A relative path that climbs out of its folder: ../something.
CLIMBING = re.compile(r"(?:\.\./)+[\w.-][\w./-]*")
IMAGE_SUFFIXES = {".svg", ".png", ".jpg", ".jpeg", ".gif"}


def ours(path):
    return not any(part in NOT_OURS or part.endswith(".egg-info") for part in path.relative_to(ROOT).parts)


def inside_the_repository(path):
    return path.resolve().is_relative_to(ROOT)


def test_every_relative_link_of_the_docs_names_a_file_of_the_repository():
    images = []
    for doc in DOCUMENTS:
        for n, line in enumerate(doc.read_text().splitlines(), 1):
            for target in LINK.findall(line):
                if re.match(r"[a-z]+:", target) or target.startswith("#"):
                    continue  # a web address or a heading of the same page
                path = doc.parent / unquote(target.split("#")[0])
                where = f"{doc.relative_to(ROOT)}:{n}: {target}"
                assert inside_the_repository(path), f"{where}: outside the repository"
                assert path.is_file(), f"{where}: no such file"
                if path.suffix in IMAGE_SUFFIXES:
                    images.append(path.resolve())
    # The screenshots are the snapshot test's own pictures, not copies of them.
    snapshots = ROOT / "tests" / "__snapshots__" / "test_tui_snapshots"
    assert images and all(image.parent == snapshots for image in images), images


def test_no_document_or_module_names_a_path_outside_the_repository():
    sources = DOCUMENTS + [p for top in ("planecal_core", "planecal_tui") for p in sorted((ROOT / top).rglob("*.py"))]
    for source in sources:
        for n, line in enumerate(source.read_text().splitlines(), 1):
            where = f"{source.relative_to(ROOT)}:{n}"
            assert "shared/seed" not in line, f"{where}: cite the thesis by its file name, 000_ce8955bc23182ce3.txt"
            for path in CLIMBING.findall(line):
                assert inside_the_repository(source.parent / path), f"{where}: {path} is outside the repository"


def test_the_model_page_names_the_thesis_by_its_file():
    assert "`000_ce8955bc23182ce3.txt`" in (ROOT / "docs" / "model.md").read_text()


def test_every_image_is_stored_once():
    seen = {}
    for path in sorted(p for p in ROOT.rglob("*") if p.suffix.lower() in IMAGE_SUFFIXES and ours(p)):
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        assert digest not in seen, f"{path.relative_to(ROOT)} is a copy of {seen[digest].relative_to(ROOT)}"
        seen[digest] = path
    assert seen
