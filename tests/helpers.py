"""Small experiments for engine tests (tiny grids: the suite runs on a 2-core CPU)."""

from __future__ import annotations

import copy
from pathlib import Path

import pandas as pd

TINY = {
    "experiment": {"name": "tiny", "title": "tiny bag-shaking experiment for tests", "seed": 3, "replicates": 8},
    "env": {"name": "bag_shake", "max_actions": 25},
    "learner": {"name": "q_lambda", "alpha": 0.1},
    "trial": {"name": "episodic", "episodes": 6},
    "table": {"metrics": ["duration_s", "reward"], "last": 3,
              "threshold": [{"name": "first_reward", "metric": "reward", "above": 0.0}]},
    "paper": [{"claim": "mean time", "metric": "duration_s", "window": "all", "value": 10.4}],
}


def tiny(**changes) -> dict:
    raw = copy.deepcopy(TINY)
    for path, value in changes.items():
        section, key = path.split("__")
        raw.setdefault(section, {})[key] = value
    return raw


def read_runs(out: Path) -> pd.DataFrame:
    df = pd.read_parquet(Path(out) / "runs.parquet")
    return df.sort_values(["cell_id", "replicate", "episode"]).reset_index(drop=True)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)


def to_toml(raw: dict) -> str:
    """Enough TOML writing for the test experiments (tables, arrays of tables, scalars, lists)."""
    lines: list[str] = []

    def table(prefix: str, d: dict):
        scalars = {k: v for k, v in d.items() if not isinstance(v, dict) and not (
            isinstance(v, list) and v and all(isinstance(x, dict) for x in v))}
        lines.append(f"[{prefix}]")
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in scalars.items())
        for k, v in d.items():
            if isinstance(v, dict):
                table(f"{prefix}.{k}", v)
            elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
                for item in v:
                    lines.append(f"[[{prefix}.{k}]]")
                    lines.extend(f"{k2} = {_toml_value(v2)}" for k2, v2 in item.items())

    for section, body in raw.items():
        if isinstance(body, list):
            for item in body:
                lines.append(f"[[{section}]]")
                lines.extend(f"{k} = {_toml_value(v)}" for k, v in item.items())
        else:
            table(section, body)
    return "\n".join(lines) + "\n"


def cli_run_small(name: str, out: Path, small: list[str], seeds: int = 2) -> str:
    """``hrljax run NAME --quiet --seeds N --set ...`` through the CLI's entry point; the summary."""
    from hrljax.cli import main

    args = ["run", name, "--quiet", "--seeds", str(seeds), "--out", str(out)]
    assert main(args + [a for s in small for a in ("--set", s)]) == 0
    return (Path(out) / "summary.md").read_text()


def assert_bad_settings_named(name: str, cases: list[tuple[str, str]], tmp_path: Path, capsys) -> None:
    """Each ``(setting, expected)``: ``hrljax run NAME --set setting`` exits with status 2 and one
    message containing ``expected`` (no traceback), before anything is written."""
    from hrljax.cli import main

    for setting, expected in cases:
        assert main(["run", name, "--quiet", "--set", setting, "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert expected in err and "Traceback" not in err, err
    assert not (tmp_path / "o").exists()
