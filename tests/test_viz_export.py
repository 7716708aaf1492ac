"""``labkit.viz.export``: notebooks as HTML pages that load MathJax from beside them."""

from __future__ import annotations

import re

import pytest

from labkit.grading.cli import main
from labkit.submission import ROOT
from labkit.viz.export import MATHJAX_FOLDER, export_html

NOTEBOOK = ROOT / "notebooks" / "00_getting_started.ipynb"


def test_pages_load_mathjax_from_beside_them(tmp_path):
    (page,) = export_html([NOTEBOOK], tmp_path)
    html = page.read_text()
    sources = re.findall(r"<script[^>]*\bsrc=[\"']([^\"']*)[\"']", html)
    assert sources and all(not s.startswith(("http:", "https:", "//")) for s in sources), sources
    mathjax = [s for s in sources if "MathJax.js" in s]
    assert mathjax == [
        f"{MATHJAX_FOLDER}/MathJax.js?config=TeX-AMS-MML_HTMLorMML-full,Safe,local/stix-web"
    ]
    assert (tmp_path / MATHJAX_FOLDER / "MathJax.js").is_file()
    assert (tmp_path / MATHJAX_FOLDER / "config" / "local" / "stix-web.js").is_file()
    assert (tmp_path / MATHJAX_FOLDER / "fonts" / "HTML-CSS" / "STIX-Web").is_dir()
    assert "$" in html and "mathjax" in html.lower()  # the notebook's maths is on the page


def test_the_command_and_bad_input(tmp_path, capsys):
    assert main(["html", str(NOTEBOOK), "--out", str(tmp_path)]) == 0
    assert "wrote 1 page with MathJax" in capsys.readouterr().out
    with pytest.raises(ValueError, match="expected .ipynb notebook files"):
        export_html([tmp_path / "missing.ipynb"], tmp_path)
