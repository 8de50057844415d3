"""Fuzzing that stays (issue 13): mutated run logs through ``sna inspect``, ``sna plot`` and
``sna inspect --recover``, mutated scenario files through ``sna validate`` and ``sna run``.

Seeded (``random.Random(seed)``; the same cases on every machine) and bounded: 90 logs x inspect
and --recover, 25 of them also plotted, 120 scenarios validated and 25 of them run (1 s), about
350 cases. Each asserts exit 0 or 2, one ``sna: error:`` line per problem on exit 2, never an
internal error or a traceback, and that nothing outside the command's output folder changed.
"""

from __future__ import annotations

import contextlib
import io
import os
import random
import shutil
from pathlib import Path

import pytest

from sna.cli import main

REPO = Path(__file__).resolve().parents[1]
SCENARIOS = sorted((REPO / "scenarios").glob("*.toml"))
EXTREMES = ["1e300", "-1e300", "0", "-1", "0.0", "1e-320", "9999999", "-9223372036854775808",
            "nan", "inf", '"x"', "[]", "{}", "true", "1e6", "1000000.0001", "360.0",
            "8192"]  # fmt: skip


def cli(*args: str) -> tuple[int, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return code, err.getvalue()


def snapshot(root: Path, outside_of: Path) -> dict[str, tuple[int, int]]:
    """(size, mtime_ns) of every file and link under ``root`` and the names of its folders,
    except under ``outside_of`` (a folder's own mtime moves when its output folder is made)."""
    found: dict[str, tuple[int, int]] = {}
    for dirpath, dirnames, filenames in os.walk(root):
        here = Path(dirpath)
        dirnames[:] = [d for d in dirnames if here / d != outside_of]
        found.update({str(here / d): (-1, -1) for d in dirnames})
        for name in filenames:
            info = (here / name).lstat()
            found[str(here / name)] = (info.st_size, info.st_mtime_ns)
    return found


def check(code: int, err: str, case: str) -> None:
    assert code in (0, 2), (case, code, err)
    assert "internal error" not in err and "Traceback" not in err, (case, err)
    if code == 2:
        lines = err.strip().splitlines()
        assert lines and all(line.startswith("sna: error: ") for line in lines), (case, err)


def mutate_bytes(data: bytes, rng: random.Random) -> bytes:
    """One of: flipped bytes, a cut, an inserted run, a zeroed span, a duplicated span."""
    out = bytearray(data)
    kind = rng.randrange(5)
    at = rng.randrange(8, len(out))  # the magic stays: the rest of the file is what is fuzzed
    if kind == 0:
        for _ in range(rng.randint(1, 16)):
            out[rng.randrange(8, len(out))] ^= 1 << rng.randrange(8)
    elif kind == 1:
        del out[at:]
    elif kind == 2:
        out[at:at] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 64)))
    elif kind == 3:
        out[at : at + rng.randint(1, 4096)] = bytes(min(4096, len(out) - at))
    else:
        span = out[at : at + rng.randint(1, 512)]
        out[rng.randrange(8, len(out)) : 0] = span
    return bytes(out)


@pytest.fixture(scope="module")
def base_log(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """A real log: the demo (kinematic, 4 s) with the laser and an obstacle ahead."""
    folder = tmp_path_factory.mktemp("base")
    text = (REPO / "scenarios" / "demo.toml").read_text().replace('"jsbsim"', '"kinematic"')
    text += '\n[sensor]\n[[obstacles]]\nkind = "cylinder"\nid = 1\ncentre_en_m = [400.0, 100.0]\n'
    text += "radius_m = 5.0\nheight_m = 200.0\n"
    (folder / "s.toml").write_text(text)
    code, err = cli("run", str(folder / "s.toml"), "--out", str(folder / "out"), "--duration", "4")
    assert code == 0, err
    return (folder / "out" / "run.mcap").read_bytes()


@pytest.mark.parametrize("block", range(3))
def test_mutated_logs_through_inspect_plot_and_recover(
    tmp_path: Path, base_log: bytes, block: int
) -> None:
    rng = random.Random(1300 + block)
    for case in range(30):
        name = f"log {block}.{case}"
        folder = tmp_path / f"case{case}"
        folder.mkdir()
        log = folder / "run.mcap"
        log.write_bytes(mutate_bytes(base_log, rng))
        before = snapshot(tmp_path, outside_of=folder)
        check(*cli("inspect", str(log)), name)
        recovered = folder / "recovered"
        check(*cli("inspect", "--recover", str(log), str(recovered / "fixed.mcap")), name)
        if case % 4 == 0:  # drawing costs about 0.5 s: a quarter of the cases
            check(*cli("plot", str(folder)), name)
        assert snapshot(tmp_path, outside_of=folder) == before, name
        assert log.read_bytes() != b"" and set(os.listdir(folder)) <= {
            "run.mcap", "recovered", "plot.png"
        }  # fmt: skip
        shutil.rmtree(folder)


def mutate_text(text: str, rng: random.Random) -> bytes:
    """One of: a value replaced by an extreme, a line dropped or doubled, a key renamed,
    characters swapped, raw bytes (invalid UTF-8 too) inserted, a cut."""
    lines = text.splitlines(keepends=True)
    kind = rng.randrange(6)
    k = rng.randrange(len(lines))
    if kind == 0:
        assignments = [i for i, line in enumerate(lines) if "=" in line and "[" not in line[:1]]
        k = rng.choice(assignments)
        key = lines[k].split("=", 1)[0]
        lines[k] = f"{key}= {rng.choice(EXTREMES)}\n"
    elif kind == 1:
        del lines[k]
    elif kind == 2:
        lines.insert(k, lines[k])
    elif kind == 3:
        lines[k] = lines[k].replace("_", "-", 1).replace("=", "= [", 1)
    elif kind == 4:
        raw = "".join(lines).encode()
        at = rng.randrange(len(raw))
        return raw[:at] + bytes(rng.randrange(256) for _ in range(rng.randint(1, 8))) + raw[at:]
    else:
        return "".join(lines)[: rng.randrange(len(text))].encode()
    return "".join(lines).encode()


@pytest.mark.parametrize("block", range(4))
def test_mutated_scenarios_through_validate_and_run(tmp_path: Path, block: int) -> None:
    rng = random.Random(1310 + block)
    for case in range(30):
        source = rng.choice(SCENARIOS)
        name = f"scenario {block}.{case} from {source.name}"
        folder = tmp_path / f"case{case}"
        folder.mkdir()
        for data in source.parent.glob("*.npy"):  # what the scenario refers to, beside it
            shutil.copy(data, folder / data.name)
        path = folder / source.name
        path.write_bytes(mutate_text(source.read_text(), rng))
        out = folder / "out"
        before = snapshot(tmp_path, outside_of=out)
        code, err = cli("validate", str(path))
        check(code, err, name)
        if case % 5 == 0 or (code == 0 and case % 3 == 0):  # a run costs about 1 s
            run_code, run_err = cli("run", str(path), "--out", str(out), "--duration", "1")
            check(run_code, run_err, name)
            assert run_code == code, (name, err, run_err)
            assert out.exists() == (run_code == 0), name
        assert snapshot(tmp_path, outside_of=out) == before, name
        shutil.rmtree(folder)
