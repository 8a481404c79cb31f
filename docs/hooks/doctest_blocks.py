"""MkDocs hook: render doctest examples (``>>>`` lines and their output) as Python code.

Docstrings keep plain doctest examples, as ``python -m doctest`` and IDEs read them; Markdown would
take each ``>>>`` for three nested blockquotes. This Markdown preprocessor wraps every run of lines
that starts with ``>>>`` (up to the next blank line) in a ``pycon`` fence before the fences are
parsed, in the pages and in the docstrings mkdocstrings renders (it uses the same extensions).
Lines inside an existing fence are left alone.
"""

from __future__ import annotations

import re
from typing import Any

from markdown import Extension, Markdown
from markdown.preprocessors import Preprocessor
from mkdocs.plugins import event_priority

FENCE = re.compile(r"^\s*(```|~~~)")
PROMPT = re.compile(r"^(\s*)>>>( |$)")


class DoctestPreprocessor(Preprocessor):
    def run(self, lines: list[str]) -> list[str]:
        out: list[str] = []
        in_fence = in_example = False
        indent = ""
        for line in lines:
            if in_example and not line.strip():
                out += [f"{indent}```", line]
                in_example = False
                continue
            if not in_example and FENCE.match(line):
                in_fence = not in_fence
            elif not in_fence and not in_example and (prompt := PROMPT.match(line)):
                indent = prompt.group(1)
                out += ["", f"{indent}```pycon"]
                in_example = True
            out.append(line)
        if in_example:
            out.append(f"{indent}```")
        return out


class DoctestExtension(Extension):
    def extendMarkdown(self, md: Markdown) -> None:  # Python-Markdown's name for the hook
        # After whitespace normalisation (30), before the fences are stashed (superfences: 25).
        md.preprocessors.register(DoctestPreprocessor(md), "doctest_blocks", 28)


@event_priority(100)  # before mkdocstrings reads the extension list for its own Markdown instances
def on_config(config: Any) -> Any:
    config["markdown_extensions"].append(DoctestExtension())
    return config
