import runpy
from pathlib import Path


def test_api_example_prints_readme_output(capsys):
    runpy.run_path(str(Path(__file__).parents[2] / "examples" / "api_example.py"))
    out = capsys.readouterr().out.strip()
    readme = (Path(__file__).parents[2] / "README.md").read_text()
    assert out and out in readme
