"""MkDocs hook: serve the committed ``results/`` files (markdown tables, figures) as pages.

The results pages are the very files the commands wrote, not copies, so the site cannot
drift from them. Only markdown and images are added.

The pages under ``docs/`` link to those files where they stand in the checkout
(``docs/results/energy.md`` -> ``../../results/energy/timing.md``), so that the links work on
GitHub and in an editor; ``on_page_markdown`` turns such a link into the file's place on the site
(``results/...`` beside ``docs/``'s pages), before MkDocs validates it.
"""

from __future__ import annotations

import posixpath
import re
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files
from mkdocs.structure.pages import Page

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "results"
KINDS = (".md", ".png")
# The target of a markdown link or image, up to its anchor: `](target#anchor)`, `](<target>)`.
LINK = re.compile(r"(\]\(\s*<?)([^)\s>#]+)")


def on_files(files: Files, config: Any) -> Files:
    for path in sorted(RESULTS.rglob("*")):
        if path.suffix in KINDS and path.is_file() and "quick" not in path.parts:
            rel = path.relative_to(ROOT).as_posix()
            files.append(File(rel, src_dir=str(ROOT), dest_dir=config["site_dir"], use_directory_urls=False))
    return files


def site_link(target: str, page_file: Path, page_uri: str) -> str:
    """The link ``target``, written from ``page_file`` in the checkout, as seen from the page
    at ``page_uri`` on the site: a file under ``results/`` is served at ``results/...``."""
    if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("/"):
        return target
    path = (page_file.parent / target).resolve()
    if not path.is_relative_to(RESULTS):
        return target
    return posixpath.relpath(path.relative_to(ROOT).as_posix(), posixpath.dirname(page_uri) or ".")


def on_page_markdown(markdown: str, page: Page, config: Any, files: Files) -> str:
    page_file = Path(page.file.abs_src_path)
    return LINK.sub(lambda m: m.group(1) + site_link(m.group(2), page_file, page.file.src_uri), markdown)
