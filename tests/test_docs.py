"""The documentation as read in the checkout (GitHub, an editor) and on the built site: every relative link
resolves where its file stands, and the home page and the results overview cover every registered id and
every results page."""

from __future__ import annotations

import html.parser
import importlib.util
import json
import os
import re
import subprocess
import sys
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
PAGES = [*sorted(DOCS.rglob("*.md")), ROOT / "README.md"]
# A markdown link or image: `[text](target "title")`, `![alt](<target>)`.
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")


def _prose(text: str) -> str:
    """``text`` without its code blocks and inline code, where a bracket is code, not a link."""
    text = re.sub(r"^(```|~~~).*?^\1", "", text, flags=re.DOTALL | re.MULTILINE)
    return re.sub(r"`[^`\n]*`", "", text)


def _relative(target: str) -> str | None:
    """The path part of a relative link; None for a URL, an absolute path or an anchor on the page."""
    parts = urlsplit(target)
    if parts.scheme or parts.netloc or target.startswith(("/", "#")):
        return None
    return unquote(parts.path) or None


def broken_links(pages: list[Path]) -> list[str]:
    """``page: target`` for every relative link of ``pages`` that names no file from the page's folder."""
    broken = []
    for page in pages:
        for target in LINK.findall(_prose(page.read_text())):
            path = _relative(target)
            if path is not None and not (page.parent / path).exists():
                broken.append(f"{_shown(page)}: {target}")
    return broken


def _shown(page: Path) -> str:
    return page.relative_to(ROOT).as_posix() if page.is_relative_to(ROOT) else str(page)


def test_every_relative_link_resolves_in_the_checkout() -> None:
    broken = broken_links(PAGES)
    assert not broken, f"{len(broken)} links name no file from where their page stands:\n" + "\n".join(broken)


def test_the_link_check_can_fail(tmp_path: Path) -> None:
    page = tmp_path / "page.md"
    page.write_text("[here](there.md) [ok](page.md#top) [web](https://example.org) `[code](nowhere.md)`\n")
    assert broken_links([page]) == [f"{_shown(page)}: there.md"]


class _Targets(html.parser.HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.targets: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        for name, value in attrs:
            if (tag, name) in {("a", "href"), ("img", "src")} and value:
                self.targets.append(value)


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("mkdocs") is None, reason="needs the docs extra (mkdocs)")
def test_every_relative_link_resolves_on_the_built_site(tmp_path: Path) -> None:
    """``mkdocs build --strict`` (no warning allowed), then every relative href and src of every built page
    names a file of the site."""
    env = os.environ | {"NO_MKDOCS_2_WARNING": "1", "PYTHONPATH": _pythonpath()}
    build = [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path)]
    done = subprocess.run(build, cwd=ROOT, env=env, capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "WARNING" not in done.stderr, done.stderr[-3000:]
    broken = []
    for page in sorted(tmp_path.rglob("*.html")):
        parser = _Targets()
        parser.feed(page.read_text())
        for target in parser.targets:
            path = _relative(target)
            if path is None:
                continue
            resolved = page.parent / path
            if not (resolved.is_file() or (resolved / "index.html").is_file()):
                broken.append(f"{page.relative_to(tmp_path)}: {target}")
    assert not broken, "\n".join(broken[:50])


def _pythonpath() -> str:
    return os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])


def _registered_ids() -> list[str]:
    """The ids ``import ris_uav_env`` registers, read in a fresh interpreter (tests register their own)."""
    code = "import json, gymnasium, ris_uav_env\n"
    code += "print(json.dumps([i for i in gymnasium.registry if i.startswith('RisUav')]))"
    env = os.environ | {"PYTHONPATH": _pythonpath()}
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


IDS = _registered_ids()
RESULTS_PAGES = sorted((DOCS / "results").glob("*.md"))
# The settings and backends beyond the paper's, each by the page that documents it.
SETTING_PAGES = ["results/realistic-ris.md", "results/multi-user.md", "results/mobility.md", "results/energy.md"]
BACKEND_PAGES = ["jax.md", "jax-ppo.md"]


def _linked(page: Path) -> set[Path]:
    return {(page.parent / p).resolve() for t in LINK.findall(_prose(page.read_text())) if (p := _relative(t))}


@pytest.mark.parametrize("page", ["index.md", "results.md"])
def test_home_and_results_overview_cover_every_id_results_page_and_backend(page: str) -> None:
    assert len(IDS) >= 4 and "RisUavMultiUserRandom-v0" in IDS
    text = (DOCS / page).read_text()
    missing = [i for i in IDS if f"`{i}`" not in text]
    linked = _linked(DOCS / page)
    missing += [p.relative_to(DOCS).as_posix() for p in RESULTS_PAGES if p.resolve() not in linked]
    missing += [p for p in SETTING_PAGES + BACKEND_PAGES if (DOCS / p).resolve() not in linked]
    assert not missing, f"docs/{page} leaves out: {', '.join(missing)}"


def test_the_home_page_shows_the_readmes_flight() -> None:
    gif = re.search(r"!\[[^\]]*\]\(([^)]*flight\.gif)\)", (ROOT / "README.md").read_text())
    assert gif, "the README lost its GIF"
    assert (DOCS / "index.md").read_text().count("(assets/flight.gif)") == 1
    assert (DOCS / "assets" / "flight.gif").resolve() == (ROOT / gif.group(1)).resolve()
