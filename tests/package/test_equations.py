"""docs/equations.md maps every equation tag the code cites (G = Garofalo, Ott, Albu-Schäffer;
M = Masuya) to its Python and C++ symbols: a tag cited in a comment or docstring of vddo/ (the
Python modules and the compiled core's C++) and missing from the table fails here, and so does a
symbol the table names that does not exist."""

import importlib
import io
import re
import tokenize
from pathlib import Path

import pytest

import vddo

PKG = Path(vddo.__file__).resolve().parent
TABLE = PKG.parent / "docs" / "equations.md"
TAG = re.compile(r"(?<![\w.])([GM]\d{1,2})(?![\w(])")


def _python_text(path: Path) -> str:
    """The comments and string literals of a module: where a citation can be (an identifier
    like ``M0`` is code, not a tag)."""
    out = []
    for tok in tokenize.generate_tokens(io.StringIO(path.read_text()).readline):
        if tok.type in (tokenize.COMMENT, tokenize.STRING):
            out.append(tok.string)
    return "\n".join(out)


def _cpp_text(path: Path) -> str:
    return "\n".join(m.group(1) for m in re.finditer(r"//(.*)", path.read_text()))


def cited() -> dict[str, set[str]]:
    """tag → the files that cite it."""
    where: dict[str, set[str]] = {}
    files = [(p, _python_text) for p in PKG.rglob("*.py")]
    files += [(p, _cpp_text) for ext in ("cpp", "hpp", "h") for p in PKG.rglob(f"*.{ext}")]
    for path, text in files:
        for tag in TAG.findall(text(path)):
            where.setdefault(tag, set()).add(str(path.relative_to(PKG.parent)))
    return where


def table() -> dict[str, tuple[str, str]]:
    """tag → (Python cell, C++ cell) of docs/equations.md."""
    rows = {}
    for line in TABLE.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 4 and TAG.fullmatch(cells[0]):
            rows[cells[0]] = (cells[-2], cells[-1])
    return rows


def test_citations_are_read_from_comments_and_strings_only(tmp_path):
    mod = tmp_path / "m.py"
    mod.write_text(
        '"""(ẍ, ν̇) from G13–G14."""\nM0 = crba(q)  # τ (G11); M12 → M14, (M3)\nG2x = 1\n'
    )
    assert TAG.findall(_python_text(mod)) == ["G13", "G14", "G11", "M12", "M14", "M3"]
    cpp = tmp_path / "m.hpp"
    cpp.write_text("double M1 = 0;  // G20 with (M8)\n")
    assert TAG.findall(_cpp_text(cpp)) == ["G20", "M8"]


def test_every_cited_tag_is_in_the_table():
    tags = cited()
    assert len(tags) >= 20, sorted(tags)  # the scan sees the code's citations at all
    missing = {t: sorted(w) for t, w in tags.items() if t not in table()}
    assert not missing, f"add these tags to docs/equations.md: {missing}"


def test_the_core_cites_its_equations():
    cpp = {t for t, w in cited().items() if any(f.startswith("vddo/core/") for f in w)}
    assert {"G11", "G20", "G24", "G29"} <= cpp, sorted(cpp)


def _python_symbols(cell: str) -> list[str]:
    return re.findall(r"`(vddo\.[\w.]+)`", cell)


@pytest.mark.parametrize("tag", sorted(table()))
def test_the_python_symbols_of_the_table_exist(tag):
    names = _python_symbols(table()[tag][0])
    assert names, f"{tag}: no Python symbol"
    for name in names:
        parts = name.split(".")
        for k in range(len(parts), 0, -1):  # the longest importable module, then attributes
            try:
                obj = importlib.import_module(".".join(parts[:k]))
            except ImportError:
                continue
            for attr in parts[k:]:
                obj = getattr(obj, attr)  # AttributeError names the stale symbol
            break
        else:
            raise AssertionError(f"{tag}: {name} is not importable")


@pytest.mark.parametrize("tag", sorted(t for t, (_, c) in table().items() if c != "—"))
def test_the_cpp_symbols_of_the_table_exist(tag):
    cpp = table()[tag][1]
    sources = "\n".join(
        p.read_text() for ext in ("cpp", "hpp", "h") for p in (PKG / "core").glob(f"*.{ext}")
    )
    for name in re.findall(r"`([A-Za-z_][\w:]*)`", cpp):
        if "::" in name:
            cls, member = name.split("::")
            assert re.search(rf"\b{cls}::{member}\(|\b{member}\(", sources), (tag, name)
        else:
            assert re.search(rf"\b{name}\b", sources), (tag, name)
