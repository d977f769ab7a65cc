"""README's result-file blocks are the files the commands wrote (pgep_py.tools.readme_files)."""
import re

from pgep_py.paths import REPO
from pgep_py.tools import readme_files


def test_readme_file_blocks_are_current():
    assert readme_files.main(["--check"]) == 0


def test_render_replaces_a_stale_block():
    text = (REPO / "README.md").read_text()
    blocks = re.findall(r"<!-- BEGIN FILE (\S+) -->", text)
    assert blocks, "README quotes at least one result file"
    stale = text.replace(f"<!-- BEGIN FILE {blocks[0]} -->\n", f"<!-- BEGIN FILE {blocks[0]} -->\nstale\n", 1)
    assert readme_files.render(stale) == readme_files.render(text)
    assert readme_files.render(stale) != stale


def test_readme_examples_have_their_output_files():
    """The fmpy example's output is spliced from the file `--run-examples` writes (and
    test_readme_blocks.py checks the example's printed numbers against it)."""
    ex = readme_files.examples((REPO / "README.md").read_text())
    assert "scripts/results/readme-fmpy-example.md" in ex.values(), ex
    for code, path in ex.items():
        assert "print(" in code, path
        assert readme_files.output_of((REPO / path).read_text()).strip(), path


def test_output_file_round_trips_and_needs_its_fence():
    out = "peak jerk 1 m/s3\nsecond line\n"
    assert readme_files.output_of(readme_files.output_file(out)) == out
    try:
        readme_files.output_of("no fence here")
    except ValueError:
        pass
    else:
        raise AssertionError("an output file without its fence is refused")
