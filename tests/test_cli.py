"""The ``melp`` command (melp.cli) and the benchmarks' statistics (melp.bench.timing)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from melp import cli
from melp.bench import timing


def run(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    return subprocess.run(args, capture_output=True, text=True, timeout=timeout)


def test_python_m_melp_help_lists_every_command() -> None:
    done = run(sys.executable, "-m", "melp", "--help")
    assert done.returncode == 0, done.stderr
    for command in ("train", "eval", "play", "bench"):
        assert f"  {command} " in done.stdout, done.stdout


def test_melp_bench_runs_the_benchmark_as_python_m_does() -> None:
    script = Path(sys.executable).with_name("melp")
    assert script.exists(), f"console script not installed next to {sys.executable}"
    done = run(str(script), "bench", "slip", "--repeats", "1", "--json")
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result["repeats"] == 1
    assert set(result["speedup_vs_scipy"]) == {"median", "min", "max", "n"}


@pytest.mark.parametrize(
    "argv",
    [
        [],
        ["nosuch"],
        ["missing"],
        ["bench", "nosuch"],
        ["bench", "slip", "--repeats", "0"],
        ["bench", "slip", "--timestep", "0.001"],
        ["bench", "train", "--timestep", "0.0007"],
        ["bench", "train", "--timestep", "fast"],
    ],
)
def test_a_user_error_is_one_line_and_exit_code_2(monkeypatch, capsys, argv) -> None:
    # "missing": a known command whose module is not installed (a command of a later version)
    monkeypatch.setitem(cli.COMMANDS, "missing", "not written yet")
    assert cli.main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1 and "error" in captured.err, captured.err
    assert "Traceback" not in captured.err


def test_a_command_plugs_in_as_a_module_or_a_package_with_main(
    monkeypatch, capsys, tmp_path
) -> None:
    import melp

    (tmp_path / "plain.py").write_text(
        "import sys\nif __name__ == '__main__':\n    print(sys.argv[1:])\n    sys.exit(4)\n"
    )
    (tmp_path / "package").mkdir()
    (tmp_path / "package" / "__init__.py").write_text("def main(argv):\n    print(argv)\n")
    monkeypatch.setattr(melp, "__path__", [*melp.__path__, str(tmp_path)])
    monkeypatch.setitem(cli.COMMANDS, "plain", "a module run as __main__")
    monkeypatch.setitem(cli.COMMANDS, "package", "a package with main(argv)")
    assert cli.main(["plain", "--flag", "x"]) == 4
    assert capsys.readouterr().out == "['--flag', 'x']\n"
    assert cli.main(["package", "--flag"]) == 0
    assert capsys.readouterr().out == "['--flag']\n"


def test_measure_interleaves_the_cases_and_counts_calls() -> None:
    calls: list[str] = []
    times = timing.measure(
        {"a": lambda: calls.append("a"), "b": lambda: calls.append("b")},
        repeats=3,
        number={"b": 2},
    )
    assert calls == ["a", "b"] + ["a", "b", "b"] * 3  # one warm-up each, then round-robin
    assert [len(v) for v in times.values()] == [3, 3]


def test_spread_is_the_median_and_range_and_ratios_are_per_repeat() -> None:
    assert timing.spread([3.0, 1.0, 2.0, 10.0]) == {"median": 2.5, "min": 1.0, "max": 10.0, "n": 4}
    assert timing.per_repeat_ratio([4.0, 9.0], [2.0, 3.0]) == [2.0, 3.0]
    assert timing.format_spread({"median": 2e-6, "min": 1e-6, "max": 3e-6}, "{:.1f}", 1e6) == (
        "2.0 (1.0–3.0)"
    )
    with pytest.raises(ValueError, match="same non-zero length"):
        timing.per_repeat_ratio([1.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="repeats"):
        timing.measure({"a": lambda: None}, repeats=0)
