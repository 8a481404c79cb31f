"""MkDocs hook: serve the committed ``results/`` files (markdown tables, figures) as pages.

The results pages are the very files the commands wrote, not copies, so the site cannot
drift from them. Only markdown and images are added.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parents[2]
KINDS = (".md", ".png")


def on_files(files: Files, config: Any) -> Files:
    for path in sorted((ROOT / "results").rglob("*")):
        if path.suffix in KINDS and path.is_file() and "quick" not in path.parts:
            rel = path.relative_to(ROOT).as_posix()
            files.append(File(rel, src_dir=str(ROOT), dest_dir=config["site_dir"], use_directory_urls=False))
    return files
