"""The one writer of benchmarks/RESULTS.md (benchmarks/_timing.record_results): a rerun puts its
run first and keeps everything the section held before (earlier runs and the notes on them);
other sections are left as they are."""
import importlib.util
from pathlib import Path

import pytest

TIMING = Path(__file__).resolve().parents[1] / "benchmarks" / "_timing.py"


@pytest.fixture(scope="module")
def timing():
    spec = importlib.util.spec_from_file_location("bench_timing", TIMING)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_rerun_keeps_the_earlier_runs_and_their_notes(timing, tmp_path):
    path = tmp_path / "RESULTS.md"
    path.write_text("# Benchmark results\n\n<!-- results: other -->\n## other\n\nkept\n<!-- end results: other -->\n\n"
                    + timing.NEW_SECTIONS_ABOVE + "\n")
    timing.record_results("bench_x.py", ["first run: 1.0 s"], command="python bench_x.py", path=path)
    text = path.read_text()
    body = text[text.index("<!-- results: bench_x.py -->"):text.index("<!-- end results: bench_x.py -->")]
    text = text.replace(body, body + "a note on the first run, by hand\n")
    path.write_text(text)
    timing.record_results("bench_x.py", ["second run: 0.5 s"], command="python bench_x.py", path=path)
    text = path.read_text()
    section = text[text.index("<!-- results: bench_x.py -->"):text.index("<!-- end results: bench_x.py -->")]
    assert section.count("## bench_x.py") == 1 and section.count("### Earlier: bench_x.py") == 1
    assert section.index("second run: 0.5 s") < section.index("### Earlier") < section.index("first run: 1.0 s") \
        < section.index("a note on the first run, by hand")
    assert "<!-- results: other -->\n## other\n\nkept\n<!-- end results: other -->" in text
    assert text.count("<!-- results: bench_x.py -->") == 1 and text.index("bench_x.py") < text.index(timing.NEW_SECTIONS_ABOVE)
    timing.record_results("bench_x.py", ["third run"], command="python bench_x.py", path=path)
    section = path.read_text().split("<!-- results: bench_x.py -->")[1]
    assert section.index("third run") < section.index("second run") < section.index("first run")
