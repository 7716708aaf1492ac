"""Notebooks as HTML pages whose maths renders offline.

JupyterLab renders a notebook's maths with the MathJax it bundles, so the lab itself needs no
network. ``jupyter nbconvert --to html`` does not: its page loads MathJax 2.7.7 from a CDN
and, opened without a network, shows the raw ``$…$`` (measured on notebook 06 in headless
Chromium with every outside request refused). :func:`export_html` writes the page with
MathJax beside it instead: MathJax 2.7.9 from the ``jupyter-server-mathjax`` package (the
``lab`` extra; 12 MB, STIX-Web fonts only), copied once into ``OUT/mathjax/`` with a small
configuration that picks those fonts (without it MathJax looks for TeX fonts the package
lacks and falls back to the browser's). The folder can be zipped and opened anywhere.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Sequence
from pathlib import Path

__all__ = ["MATHJAX_FOLDER", "export_html"]

#: the folder beside the pages that holds MathJax
MATHJAX_FOLDER = "mathjax"
_CONFIG = "local/stix-web.js"
_CONFIG_TEXT = """\
MathJax.Hub.Config({
  "HTML-CSS": {availableFonts: [], preferredFont: null, webFont: "STIX-Web", imageFont: null},
  SVG: {font: "STIX-Web"}
});
MathJax.Ajax.loadComplete("[MathJax]/config/local/stix-web.js");
"""
_URL = f"{MATHJAX_FOLDER}/MathJax.js?config=TeX-AMS-MML_HTMLorMML-full,Safe,local/stix-web"


def _mathjax_source() -> Path:
    try:
        import jupyter_server_mathjax
    except ImportError:
        raise ImportError(
            "exporting notebooks with offline maths needs the lab extra: "
            "pip install -e '.[lab]' (it brings jupyter-server-mathjax)"
        ) from None
    return Path(jupyter_server_mathjax.__file__).with_name("static")


def _copy_mathjax(out: Path) -> None:
    target = out / MATHJAX_FOLDER
    if not (target / "MathJax.js").is_file():
        shutil.copytree(_mathjax_source(), target, dirs_exist_ok=True)
    config = target / "config" / _CONFIG
    config.parent.mkdir(parents=True, exist_ok=True)
    config.write_text(_CONFIG_TEXT)


def export_html(notebooks: Sequence[str | os.PathLike], out: str | os.PathLike) -> list[Path]:
    """Write each notebook as ``OUT/<name>.html`` with MathJax in ``OUT/mathjax/``; the pages.

    The notebooks are converted as they are (with their outputs, if they have any); run them
    first (``jupyter nbconvert --execute``) for a page with figures.
    """
    import nbformat
    from nbconvert import HTMLExporter

    paths = [Path(n) for n in notebooks]
    missing = [str(p) for p in paths if p.suffix != ".ipynb" or not p.is_file()]
    if missing:
        raise ValueError(f"expected .ipynb notebook files, got {', '.join(missing)}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    _copy_mathjax(out)
    exporter = HTMLExporter(mathjax_url=_URL, require_js_url="")
    pages = []
    for path in paths:
        body, _ = exporter.from_notebook_node(nbformat.read(path, as_version=4))
        page = out / f"{path.stem}.html"
        page.write_text(body, encoding="utf-8")
        pages.append(page)
    return pages
