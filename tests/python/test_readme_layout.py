"""README's layout block (between <!-- BEGIN LAYOUT --> and <!-- END LAYOUT -->) against the tree:
every path it names exists, and every entry of src/ (folder or top-level file) is named, so the
block can neither list a file that is gone nor miss a layer."""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def layout_block() -> str:
    text = (ROOT / "README.md").read_text()
    m = re.search(r"<!-- BEGIN LAYOUT -->\n```\n(.*?)```\n<!-- END LAYOUT -->", text, re.S)
    assert m, "README.md has no layout block"
    return m.group(1)


def named_paths(block: str) -> list[str]:
    """The path at the start of each entry line (continuation lines and layer headings start
    with blanks)."""
    out = []
    for line in block.splitlines():
        if not line or line[0] == " ":
            continue
        head = line.split("   ")[0].strip()
        for part in head.split(","):
            out.append(part.strip())
    return out


def test_every_named_path_exists():
    missing = [p for p in named_paths(layout_block()) if not (ROOT / p).exists()]
    assert not missing, f"README layout names paths that do not exist: {missing}"


def test_every_src_entry_is_named():
    named = set(named_paths(layout_block()))
    entries = sorted(
        f"src/{e.name}/" if e.is_dir() else f"src/{e.name}" for e in (ROOT / "src").iterdir()
    )
    missing = [e for e in entries if e not in named]
    assert not missing, f"README layout misses {missing}"


def test_every_file_of_a_described_folder_is_named():
    """A folder whose entry lists its files (name.rs) names all of them."""
    block = layout_block()
    entries = re.split(r"\n(?=\S)", block)
    missing = []
    for entry in entries:
        head = entry.split("   ")[0].strip()
        if not head.endswith("/") or not head.startswith("src/"):
            continue
        listed = set(re.findall(r"\b([a-z_0-9]+\.rs)\b", entry))
        if not listed:
            continue
        for f in (ROOT / head).iterdir():
            if f.suffix == ".rs" and f.name not in listed:
                missing.append(f"{head}{f.name}")
    assert not missing, f"README layout lists some files of a folder but not {missing}"
