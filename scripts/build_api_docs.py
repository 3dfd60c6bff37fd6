"""Build the API reference (pdoc, HTML in build/api/) and fail on any problem.

    python scripts/build_api_docs.py [-o build/api] [MODULE ...]   # `make docs`; exit 1 on a problem

1. pdoc's own warnings (import errors, unresolvable __all__ entries, bad type
   annotations, failed `.. include::`) are collected, all of them, instead of
   being printed as "Warn:" lines with exit status 0.
2. The rendered docstrings are scanned for what pdoc renders silently wrong:
   - raw ``double backticks`` left in the text (a code span broken over two lines),
   - reST roles left as text (:func:`x`, :class:`x`, ...),
   - "Word::" (reST literal-block marker that pdoc leaves visible),
   - <code>ntheo_pin.something</code> that is not a link: a reference to an object
     that is not documented (private, or a constant without a docstring).
"""

from __future__ import annotations

import argparse
import os
import pkgutil
import re
import shutil
import sys
import time
import warnings
from html.parser import HTMLParser
from pathlib import Path

import pdoc
import pdoc.render

ROLE = re.compile(r":(func|class|meth|mod|attr|data|exc|obj):`")


class DocScan(HTMLParser):
    def __init__(self, package):
        super().__init__(convert_charrefs=True)
        self.package = package
        self.depth = 0  # >0 inside <div class="docstring">
        self.in_a = 0
        self.code = None  # text of the current <code> (outside <a>), else None
        self.last_id = ""
        self.findings = []
        self.text = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "id" in a and tag in ("section", "div") and self.depth == 0:
            self.last_id = a["id"]
        if tag == "div":
            if self.depth or "docstring" in (a.get("class") or "").split():
                self.depth += 1
        elif self.depth and tag == "a":
            self.in_a += 1
            self.code = None  # <code><a>..</a></code>: pdoc resolved it
        elif self.depth and tag == "code" and not self.in_a:
            self.code = ""
        elif self.depth and tag == "pre":
            self.in_a += 1000  # ignore code blocks entirely

    def handle_endtag(self, tag):
        if tag == "div" and self.depth:
            self.depth -= 1
            if not self.depth:
                self.check("".join(self.text))
                self.text = []
        elif self.depth and tag == "a":
            self.in_a -= 1
        elif self.depth and tag == "pre":
            self.in_a -= 1000
        elif self.depth and tag == "code" and self.code is not None:
            c = self.code.strip()
            if re.fullmatch(rf"~?{self.package}(\.\w+)+(\(\))?", c):
                self.findings.append((self.last_id, f"unresolved reference `{c}`"))
            self.code = None

    def handle_data(self, data):
        if not self.depth:
            return
        if self.code is not None:
            self.code += data
        if self.in_a < 1000:
            self.text.append(data)

    def check(self, text):
        for m in re.finditer(r"``[^`]", text):
            s = text[max(0, m.start() - 30) : m.end() + 30].replace("\n", " ")
            self.findings.append((self.last_id, f"raw `` in text: ...{s}..."))
            break
        for m in ROLE.finditer(text):
            self.findings.append((self.last_id, f"reST role left as text: {text[m.start() : m.start() + 50]!r}"))
            break
        for m in re.finditer(r"\w::\s*$", text, re.M):
            where = text[max(0, m.start() - 20) : m.end()].strip()
            self.findings.append((self.last_id, f"literal-block marker left as text: {where!r}"))


def build(out: Path, modules: list[str]) -> int:
    """Build into ``out``, print every problem; the number of problems."""
    pdoc.render.configure(docformat="google")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pdoc.pdoc(*modules, output_directory=out)
    n = 0
    for w in caught:
        if "but a module with this name has already been added" in str(w.message):
            continue  # a package spec already added its submodules: harmless
        if issubclass(w.category, UserWarning) and "pdoc" in w.filename:
            print(f"pdoc warning: {w.message}")
            n += 1
    package = modules[0].split(".")[0]
    for html in sorted(out.rglob("*.html")):
        if html.name == "index.html":
            continue
        scan = DocScan(package)
        scan.feed(html.read_text())
        for where, what in scan.findings:
            print(f"{html.relative_to(out)}#{where}: {what}")
            n += 1
    return n


def public_modules(package: str = "ntheo_pin") -> list[str]:
    """``package`` and every submodule without a leading underscore in its dotted name."""
    pkg = __import__(package)
    names = [package] + [m.name for m in pkgutil.walk_packages(pkg.__path__, package + ".")]
    return sorted(n for n in names if not any(part.startswith("_") for part in n.split(".")))


def main(argv: list[str] | None = None) -> int:
    """Build the API reference; 0 when pdoc and the scan found nothing, else 1."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "-o", "--output", default=os.path.join("build", "api"), help="output folder, emptied first (default build/api)"
    )
    ap.add_argument("modules", nargs="*", help="modules to document (default: ntheo_pin and all its public submodules)")
    args = ap.parse_args(argv)
    # pdoc walks every submodule of a package spec: exclude the private ones
    modules = args.modules or public_modules() + [r"!ntheo_pin\..*\._"]  # (regular expression)
    out = Path(args.output)
    if out.exists():
        shutil.rmtree(out)
    t0 = time.perf_counter()
    n = build(out, modules)
    pages = len(list(out.rglob("*.html")))
    print(f"API reference: {pages} pages in {out}/ ({time.perf_counter() - t0:.1f} s), {n} problem(s)")
    return 1 if n else 0


if __name__ == "__main__":
    sys.exit(main())
